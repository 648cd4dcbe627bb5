"""Contact measured: the winding-number inside test against its textbook definition and
against shapes whose inside is known analytically, and the raw penetration the runner
records recounted from the frames a stand-in solver produced."""

import json

import numpy as np
import pytest

from blanketgen.mesh.inside import distance_to_mesh, inside, solid_angle_winding_number, winding_number

from test_runner import Blank, _run


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array(
        [
            [0, 2, 3],
            [0, 3, 1],
            [4, 5, 7],
            [4, 7, 6],
            [0, 1, 5],
            [0, 5, 4],
            [2, 6, 7],
            [2, 7, 3],
            [0, 4, 6],
            [0, 6, 2],
            [1, 3, 7],
            [1, 7, 5],
        ]
    )
    return v, _outward(v, f)


def _outward(v, f):
    """Faces turned so their normals point away from the (convex) shape's centre."""
    f = f.copy()
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    flip = np.einsum("ij,ij->i", n, v[f].mean(1) - v.mean(0)) < 0
    f[flip] = f[flip][:, ::-1]
    return f


def _sphere(r=0.3, n=24):
    th, ph = np.meshgrid(np.linspace(0, np.pi, n), np.linspace(0, 2 * np.pi, 2 * n, endpoint=False), indexing="ij")
    v = r * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
    from scipy.spatial import ConvexHull

    return v, _outward(v, ConvexHull(v).simplices)


def test_winding_numbers_count_overlaps_and_match_the_solid_angle_definition():
    a, fa = _box([0, 0, 0], [1, 1, 1])
    b, fb = _box([0.5, 0.2, 0.2], [1.5, 0.8, 0.8])  # overlaps a: a self-intersecting union
    v, f = np.concatenate([a, b]), np.concatenate([fa, fb + 8])
    rng = np.random.default_rng(0)
    p = rng.uniform(-0.2, 1.7, (3000, 3))
    w = winding_number(p, v, f)
    in_a = (p > 0).all(1) & (p < 1).all(1)
    in_b = (p > [0.5, 0.2, 0.2]).all(1) & (p < [1.5, 0.8, 0.8]).all(1)
    assert np.array_equal(w, in_a.astype(int) + in_b.astype(int))
    assert np.array_equal(np.round(solid_angle_winding_number(p[:300], v, f)).astype(int), w[:300])
    assert np.array_equal(winding_number(p, v, f[:, ::-1]), -w)  # inward-facing: the sign flips


@pytest.mark.parametrize("thin", [0, 1, 2])
def test_winding_numbers_are_right_whichever_axis_the_mesh_is_thinnest_along(thin):
    """The ray runs along the thinnest axis: a lying person's front to back, whatever the
    world's axes. Two overlapping slabs thin along x, y or z, each point counted analytically."""
    lo_a, hi_a, lo_b, hi_b = np.zeros(3), np.ones(3), np.array([0.4, 0.3, 0.5]), np.array([1.6, 0.9, 1.3])
    lo_a[thin], hi_a[thin], lo_b[thin], hi_b[thin] = 0.0, 0.2, 0.1, 0.25
    a, fa = _box(lo_a, hi_a)
    b, fb = _box(lo_b, hi_b)
    v, f = np.concatenate([a, b]), np.concatenate([fa, fb + 8])
    p = np.random.default_rng(thin).uniform(-0.1, 1.7, (4000, 3))
    p[:, thin] = np.random.default_rng(9).uniform(-0.05, 0.3, len(p))
    want = ((p > lo_a) & (p < hi_a)).all(1).astype(int) + ((p > lo_b) & (p < hi_b)).all(1).astype(int)
    assert np.array_equal(winding_number(p, v, f), want)
    assert np.array_equal(winding_number(p, v, f[:, ::-1]), -want)


def test_inside_and_depth_on_a_sphere():
    v, f = _sphere()
    rng = np.random.default_rng(1)
    p = rng.uniform(-0.35, 0.35, (4000, 3))
    r = np.linalg.norm(p, axis=1)
    ins = inside(p, v, f)
    clear = np.abs(r - 0.3) > 0.01  # the tessellated sphere lies within 1 cm of the true one
    assert np.array_equal(ins[clear], r[clear] < 0.3)
    d = distance_to_mesh(p[:50], v, f)
    assert np.abs(d - np.abs(r[:50] - 0.3)).max() < 0.01


class SinkK:
    """A stand-in solver: from frame 1 on, k blanket vertices sit at the centre of the toy
    body's pelvis octahedron (3 cm tips: 17.3 mm from its faces); the rest at rest."""

    def __init__(self, k=5):
        self.k, self.raw, self.centres = k, [], []

    def simulate(self, job, on_frame=None):
        self.job = job
        pelvis = slice(0, 6)  # the toy model's first octahedron
        for i in range(job.frames):
            v = job.blankets[0].rest_vertices.astype(np.float32).copy()
            self.centres.append(job.colliders[0].vertices[(i + 1) * job.substeps - 1][pelvis].mean(0))
            if i >= 1:
                v[: self.k] = self.centres[-1]
            self.raw.append(v)
            if not on_frame(i, v[None]):
                break


def test_the_recorded_raw_penetration_is_what_the_solver_left_recounted_independently(tmp_path, smpl_body):
    sim = SinkK()
    result = _run(tmp_path, smpl_body, sim, n_frames=4)
    seg = result.segments[0]
    body = json.loads((tmp_path / "out" / "segments.json").read_text())["segments"][0]
    assert body["penetration"] == seg.outcome.penetration
    me = seg.outcome.penetration[f"person_{seg.person_id}"]
    # Recount: an octahedron |x|+|y|+|z| < 0.03 about the pelvis' centre is inside-analytic.
    kept = seg.end - seg.start
    assert me["vertex_frames"] == sim.k * (kept - 1)  # every frame but the first
    depth_mm = 1000 * 0.03 / np.sqrt(3)
    assert me["max_mm"] == pytest.approx(depth_mm, abs=0.01) and me["p95_mm"] == pytest.approx(depth_mm, abs=0.1)
    assert seg.outcome.penetration["bed"]["vertex_frames"] == 0
    assert seg.outcome.projected_vertices == sim.k * (kept - 1) and seg.outcome.inside_after_projection == 0
    tot = result.report["splits"]["train"]["sequences"]["fixture_seq"]["penetration"]
    assert tot[f"person_{seg.person_id}"]["vertex_frames"] >= me["vertex_frames"]
    # What was written lies outside the octahedron: projected onto its surface, plus the gap.
    blanket = np.load(tmp_path / "out" / "work" / seg.task_id / "blanket.npy")
    l1 = np.abs(blanket[1:, : sim.k] - np.array(sim.centres[1:kept])[:, None]).sum(-1)
    assert blanket.shape[0] == kept and (l1 >= 0.03 - 1e-5).all() and (l1 < 0.031).all()
    # The surface the renderer draws: the written blanket subdivided as mesh.subdivision
    # does it (checked against Blender's modifier in test_blender), every point tested
    # against the body and the bed box, none skipped.
    from blanketgen.mesh.subdivision import subdivide_grid

    job = sim.job
    bed_v, bed_q = job.plan.bed_box()
    bed_f = np.concatenate([bed_q[:, [0, 1, 2]], bed_q[:, [0, 2, 3]]])
    n = int(np.sqrt(blanket.shape[1])) - 1
    recount = 0
    for i in range(kept):
        surface = subdivide_grid(blanket[i], n, 2)
        body_v = job.colliders[0].vertices[(i + 1) * job.substeps - 1]
        recount += int((inside(surface, body_v, job.colliders[0].faces) | inside(surface, bed_v, bed_f)).sum())
    assert body["inside_rendered"] == seg.outcome.inside_rendered == recount
    assert recount > 0  # the spikes the sunk vertices leave dip into the octahedron between them


def test_the_deepest_raw_penetration_cuts_the_segment(tmp_path, smpl_body):
    result = _run(tmp_path, smpl_body, SinkK(), {"qc.max_penetration_m": 0.01}, n_frames=4)
    first = result.segments[0]
    assert (first.start, first.end, first.reason) == (0, 1, "blanket_inside_body_or_bed")


@pytest.fixture
def smpl_body(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    return SmplBody(tmp_path / "smpl")


__all__ = ["Blank"]


def test_coverage_is_judged_on_the_whole_silhouette_even_at_the_frame_edge():
    """A person mostly outside the frame, under a blanket: covered, not 'not over subject'."""
    from blanketgen.camera import Intrinsics
    from blanketgen.config import QcConfig
    from blanketgen.mesh.grid import grid
    from blanketgen.scene.placement import Frame3, ScenePlan
    from blanketgen.simulate.qc import FrameQC

    body, faces = _box([-0.2, -0.8, 2.9], [0.2, 0.8, 3.1])  # a standing person-sized box 3 m ahead
    local, quads = grid((1.9, 0.9), 10)
    blanket = Frame3(np.array([0.0, 0.0, 2.85]), np.eye(3)[[1, 0, 2]]).to_world(local)  # 5 cm in front of it
    plan = ScenePlan(
        np.array([0.0, 0.0, 1.0]), Frame3(np.array([0.0, 0.0, 3.5]), np.eye(3)), (3.0, 3.0), 0.3, blanket, quads
    )
    K = Intrinsics(100.0, 100.0, -4.0, 32.0, 48, 64)  # principal point left: the box spans x = -10.9 to 2.9 px
    qc = FrameQC(QcConfig(), 0.0005, plan, [("person_0", body[None], faces)], K=K, cameras=np.eye(4)[None])
    assert qc.coverage(0, blanket) > 0.9
    assert qc.coverage(0, blanket + [2.0, 0.0, 0.0]) == 0.0  # the same blanket beside the person


def test_coverage_is_not_judged_on_a_person_out_of_the_picture():
    """A camera looking past a person (a circling camera passing close by): no frame of
    theirs is cut as 'not over subject', whatever the blanket does there."""
    from blanketgen.camera import Intrinsics
    from blanketgen.config import QcConfig
    from blanketgen.mesh.grid import grid
    from blanketgen.scene.placement import Frame3, ScenePlan
    from blanketgen.simulate.qc import FrameQC

    body, faces = _box([-0.2, -0.8, 2.9], [0.2, 0.8, 3.1])
    local, quads = grid((1.9, 0.9), 10)
    blanket = Frame3(np.array([0.0, 0.0, 2.85]), np.eye(3)[[1, 0, 2]]).to_world(local)
    plan = ScenePlan(
        np.array([0.0, 0.0, 1.0]), Frame3(np.array([0.0, 0.0, 3.5]), np.eye(3)), (3.0, 3.0), 0.3, blanket, quads
    )
    beside = blanket + [2.0, 0.0, 0.0]
    far = QcConfig(falloff_distance_m=5.0)  # so that only the coverage check can cut the frame
    for cx in (-40.0, 60.0):  # the box wholly left (x = -46.9 to -33.1 px) or right (53.1 to 66.9) of the 48 px image
        qc = FrameQC(
            far,
            0.0005,
            plan,
            [("person_0", body[None], faces)],
            K=Intrinsics(100.0, 100.0, cx, 32.0, 48, 64),
            cameras=np.eye(4)[None],
        )
        assert np.isnan(qc.coverage(0, beside))
        assert qc.check(0, beside) is not None  # kept
    # In the picture, the blanket beside the person is judged: the frame is cut.
    seen = FrameQC(
        far,
        0.0005,
        plan,
        [("person_0", body[None], faces)],
        K=Intrinsics(100.0, 100.0, 24.0, 32.0, 48, 64),
        cameras=np.eye(4)[None],
    )
    assert seen.coverage(0, beside) == 0.0
    assert seen.check(0, beside) is None and seen.reason == "blanket_not_over_subject"


def test_closest_points_sign_a_big_mesh_s_far_vertices_right():
    """int32 faces of a mesh of 100,000 vertices: edge (0, 1) and edge (42949, 67297) must
    not share one pseudonormal (their keys, low x V + high, overflow 32 bits): the same two
    boxes numbered compactly give the same distances and normals."""
    from blanketgen.mesh.closest import closest_points

    v, f = _box([0, 0, 0], [1, 1, 1])
    mirrored = v * [-1, -1, 1] + [4.0, 1.0, 0.0]  # turned about z: its edge (0, 1) faces +x and +y
    far = np.array([42949, 67297, 42950, 42951, 42952, 42953, 42954, 42955])
    big = np.full((100_000, 3), 50.0)
    big[:8], big[far] = v, mirrored
    p = np.array([[-0.01, -0.01, 0.5], [4.01, 1.01, 0.5], [0.5, 0.4, 0.3], [3.5, 0.6, 0.7], [1.2, 0.5, 0.5]])
    got = closest_points(p, big, np.concatenate([f, far[f]]).astype(np.int32))
    want = closest_points(p, np.concatenate([v, mirrored]), np.concatenate([f, f + 8]).astype(np.int32))
    assert np.allclose(got[0], want[0]) and np.allclose(got[2], want[2])
    assert np.array_equal(np.sign(got[0]), [1, 1, -1, -1, 1])
