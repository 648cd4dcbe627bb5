import numpy as np
import pytest

from blanketgen.composite import alpha_over
from blanketgen.config import BlanketGenConfig, ConfigError, load_config, load_config_dict
from blanketgen.runner.context import valid_runs
from blanketgen.simulate.segments import next_start


def test_next_start_is_max_of_end_and_stride():
    assert next_start(0, 100, 48) == 100  # long video: continue where it ended
    assert next_start(0, 10, 48) == 48  # fell off early: skip ahead, never stall
    assert next_start(48, 48, 48) == 96  # fell off while settling
    assert next_start(0, 10, 48, "view_turned") == 10  # no cloth failure: the next bed faces the new view at once
    assert next_start(5, 5, 48, "view_turned") == 53  # but never stall on a segment that kept nothing
    assert next_start(0, 10, 48, "cloth_overstretched") == 48
    # A camera passing close to the person sees the first bed edge on: the next bed faces it,
    # once the segment kept as many frames as the restart will settle (24 here).
    assert next_start(0, 30, 48, "blanket_not_over_subject", 24) == 30
    assert next_start(0, 24, 48, "blanket_not_over_subject", 24) == 24
    assert next_start(0, 23, 48, "blanket_not_over_subject", 24) == 48  # a blanket that keeps slipping off
    assert next_start(15, 15, 48, "blanket_not_over_subject", 0) == 63  # the new bed covered nothing either
    assert next_start(0, 1, 48, "view_turned", 24) == 1  # a turned view restarts after any frame kept


def test_a_coverage_cut_that_keeps_recurring_is_not_one_video_per_frame():
    """A blanket that slides off one frame after every restart: the stride, not 1-frame videos."""
    start, videos = 0, 0
    while start < 200:
        end = start + 1  # each segment keeps one frame, then coverage cuts it
        videos += 1
        start = next_start(start, end, 48, "blanket_not_over_subject", settle_frames=24)
    assert videos == 5  # one every 48 frames: the dissertation's stride


def test_schedule_never_overlaps_and_waits_a_stride_after_a_short_video():
    ends_after = [120, 15, 30, 200]  # frames each attempt would last before the blanket falls off
    covered, starts = [], [0]
    for length in ends_after:
        covered += range(starts[-1], starts[-1] + length)  # the original frames this video covers
        starts.append(next_start(starts[-1], starts[-1] + length, 48))
    assert len(covered) == len(set(covered))
    # By hand: 0-120 restarts at its end; 120-135 and 168-198 are shorter than the stride.
    assert starts == [0, 120, 168, 216, 416]


def test_valid_runs_split_at_invalid_frames():
    assert valid_runs(np.array([1, 1, 0, 0, 1, 1, 1, 0, 1], bool)) == [(0, 2), (4, 7), (8, 9)]
    assert valid_runs(np.zeros(3, bool)) == []


def test_composite_changes_pixels_only_where_alpha_is_positive():
    rng = np.random.default_rng(0)
    photo = rng.integers(0, 256, (40, 30, 3), dtype=np.uint8)
    render = np.zeros((40, 30, 4), np.float32)
    render[10:20, 5:15] = [0.2, 0.9, 0.1, 1.0]
    render[20:22, 5:15] = [0.2, 0.9, 0.1, 0.5]
    out = alpha_over(photo, render)
    changed = np.any(out != photo, axis=-1)
    assert not changed[render[..., 3] == 0].any()
    assert changed[10:20, 5:15].all()
    assert np.array_equal(out[12, 6], np.round(np.array([0.2, 0.9, 0.1]) * 255).astype(np.uint8))


def test_config_defaults_are_the_dissertations():
    c = BlanketGenConfig()
    assert (
        c.cloth.grid_quads,
        c.render.subdivision_levels,
        c.cloth.blender.quality,
        c.cloth.blender.collision_quality,
    ) == (75, 2, 10, 15)
    assert (
        c.cloth.blender.collision_distance_m == 0.0005
        and c.schedule.settle_frames == 24
        and c.schedule.min_segment_stride == 48
    )
    assert c.render.sheen_weight == 1.0 and c.render.specular_ior_level == 0.16


def test_config_errors_name_the_field(tmp_path):
    with pytest.raises(ConfigError, match=r"cloth\.blender\.quality"):
        load_config_dict({"cloth": {"blender": {"quality": 0}}})
    with pytest.raises(ConfigError, match=r"cloth\.qualty.*[Ee]xtra"):
        load_config_dict({"cloth": {"qualty": 3}})
    p = tmp_path / "c.yaml"
    p.write_text("render:\n  samples: 8\n")
    assert load_config(p).render.samples == 8
    with pytest.raises(ConfigError, match="smpl_dir"):
        load_config_dict({"body_model": "smpl"})


def test_quality_checks_on_constructed_geometry():
    from blanketgen.mesh.closest import signed_distance
    from blanketgen.mesh.grid import grid
    from blanketgen.simulate.quality import inside_box, resolve_penetration, stretch_ratio

    # A unit cube, outward faces; points 0.1 inside and 0.2 outside.
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    f = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    sd = signed_distance(np.array([[0.5, 0.5, 0.9], [0.5, 0.5, 1.2]]), v, f, k=8)
    assert np.allclose(sd, [-0.1, 0.2])
    fixed, depth, moved = resolve_penetration(np.array([[0.5, 0.5, 0.9], [0.5, 0.5, 1.2]]), v, f, offset=0.01)
    assert depth == pytest.approx(0.1) and moved == 1
    assert np.allclose(fixed, [[0.5, 0.5, 1.01], [0.5, 0.5, 1.2]], atol=1e-6)  # onto the face, 1 cm out
    rest, quads = grid((1.0, 1.0), 2)
    assert stretch_ratio(rest * [1.5, 1.0, 1.0], rest, quads) == pytest.approx(1.5)
    axes = np.eye(3)
    inside = inside_box(np.array([[0, 0, 0.1], [0.6, 0, 0.1], [0, 0, -0.1]]), np.zeros(3), axes, (1.0, 1.0), 0.3)
    assert inside.tolist() == [True, False, False]  # hanging past the edge, or in front, is not inside


def _winding_number(points, v, f):
    """Generalised winding number (Van Oosterom-Strackee), slow and exact: 1 inside, 0 outside."""
    a, b, c = (v[f[:, k]][None] - points[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    num = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    den = la * lb * lc + (a * b).sum(-1) * lc + (b * c).sum(-1) * la + (c * a).sum(-1) * lb
    return np.arctan2(num, den).sum(1) / (2 * np.pi)


def test_signed_distance_sign_matches_the_winding_number_near_the_body(anny_body):
    from blanketgen.mesh.closest import signed_distance

    # Legs a little apart: on SMPL's skeleton, legs straight down, anny's inner thighs
    # overlap, and inside an overlap (as inside the eyeballs below) "inside" means inside
    # the union, which a nearest-surface sign cannot tell.
    pose = np.zeros((1, 24, 3))
    pose[0, 1, 2], pose[0, 2, 2] = 0.15, -0.15
    out = anny_body.pose(pose.reshape(1, 72), np.zeros(10), np.zeros((1, 3)), root_world=np.zeros((1, 3)))
    v, f = out.vertices[0].astype(np.float64), out.faces
    # The skin only: anny's eyeballs are separate closed shells inside the head.
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    _, label = connected_components(
        coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(v),) * 2), directed=False
    )
    skin = np.argmax(np.bincount(label))
    f = f[label[f[:, 0]] == skin]
    used = np.unique(f)
    rng = np.random.default_rng(0)
    # Points within 1 cm of the surface, hands and feet included (thin, concave places).
    pts = v[rng.choice(used, 400, replace=False)] + rng.normal(0, 0.006, (400, 3))
    sd = signed_distance(pts, v, f)
    inside = _winding_number(pts, v, f) > 0.5
    assert np.array_equal(sd < 0, inside)
    assert np.abs(sd).max() < 0.05


def test_resolve_box_pushes_through_the_nearest_face():
    from blanketgen.simulate.quality import inside_box, resolve_box

    pts = np.array([[0.0, 0.0, 0.004], [0.49, 0.0, 0.1], [0.0, 0.0, -0.1]])
    fixed, depth, moved = resolve_box(pts, np.zeros(3), np.eye(3), (1.0, 1.0), 0.3, offset=0.001)
    assert moved == 2 and depth == pytest.approx(0.01)
    assert np.allclose(fixed, [[0, 0, -0.001], [0.501, 0, 0.1], [0, 0, -0.1]], atol=1e-6)
    assert not inside_box(fixed, np.zeros(3), np.eye(3), (1.0, 1.0), 0.3, margin=0.0).any()
