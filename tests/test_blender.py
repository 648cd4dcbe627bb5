"""Real Blender: camera round trip through Cycles, cloth over the body, composite of a render."""

import numpy as np
import pytest

from blanketgen.camera import Intrinsics, project, world_to_camera
from blanketgen.composite import alpha_over
from blanketgen.config import BlanketGenConfig
from blanketgen.mesh.closest import signed_distance
from blanketgen.mesh.grid import grid
from blanketgen.render.base import BlanketLook, RenderFrame, RenderJob
from blanketgen.runner.demo import knee_bend_poses, look_at
from blanketgen.scene.placement import Frame3, ScenePlan, plan_scene
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider
from blanketgen.simulate.quality import inside_box, resolve_box, resolve_penetration

pytestmark = [pytest.mark.slow, pytest.mark.blender]


def _far_bed(n):
    return ScenePlan(
        n,
        Frame3(50 * n, np.stack([np.cross(n, [1.0, 0, 0]), [1.0, 0, 0], n])),
        (0.2, 0.2),
        0.1,
        np.zeros((0, 3)),
        np.zeros((0, 4), int),
    )


def test_a_point_rendered_by_cycles_lands_where_our_camera_projects_it():
    from blanketgen.blender.cycles import CyclesRenderer

    K = Intrinsics(70.0, 70.0, 37.3, 21.8, 64, 48)  # principal point off centre
    E = look_at(np.array([0.3, 0.2, -2.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    centre = np.array([0.12, -0.05, 0.1])
    local, quads = grid((0.15, 0.15), 2)
    n = E[2, :3]
    axes = np.stack([E[0, :3], E[1, :3], n])
    patch = Frame3(centre, axes).to_world(local)
    cfg = BlanketGenConfig().with_overrides(**{"render.samples": 4, "render.subdivision_levels": 0})
    job = RenderJob(K, [], _far_bed(n), (BlanketLook(0, quads, (1.0, 1.0, 1.0)),), cfg.render, "blanket")
    (rgba,) = CyclesRenderer().render(job, [RenderFrame(E, [], [patch])])
    a = rgba[..., 3]
    assert a.max() > 0.9 and (a > 0).sum() < 150
    ys, xs = np.mgrid[: a.shape[0], : a.shape[1]]
    uv = np.array([(a * xs).sum() / a.sum(), (a * ys).sum() / a.sum()])
    expected = project(world_to_camera(centre, E), K)
    assert np.abs(uv - expected).max() < 0.5, (uv, expected)


@pytest.fixture(scope="module")
def draped(anny_body):
    from blanketgen.blender.cloth import BlenderCloth

    n = 5
    poses = knee_bend_poses(32)[10 : 10 + n]
    body = anny_body.pose(poses, np.zeros(10), None, root_world=np.zeros((n, 3)))
    E = np.tile(look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (n, 1, 1))
    cfg = BlanketGenConfig().with_overrides(**{"cloth.grid_quads": 45})
    plan = plan_scene(body.vertices, body.joints, E, cfg.scene, cfg.cloth.grid_quads)
    job = ClothJob(
        (Collider(0, body.vertices, body.faces),),
        (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads, cfg.scene.blanket_size_m),),
        plan,
        cfg.cloth,
        cfg.schedule.settle_frames,
        fps=30.0,
    )
    blanket = BlenderCloth().simulate(job)
    assert blanket.shape[1] == 1  # one blanket
    blanket = blanket[:, 0]
    return body, plan, blanket, E, cfg


def test_blanket_lies_on_the_body_and_never_inside_body_or_bed(draped):
    body, plan, blanket, _, cfg = draped
    shell = cfg.cloth.collider_thickness_m  # Blender keeps cloth this far off a collider
    assert blanket.shape == (len(body.vertices), 46 * 46, 3) and np.isfinite(blanket).all()
    for i in range(len(blanket)):
        raw = signed_distance(blanket[i], body.vertices[i], body.faces)
        assert raw.min() > -cfg.qc.max_penetration_m, (
            f"frame {i}: the solver failed ({-raw.min() * 1000:.1f} mm inside)"
        )
        assert (raw < 0).sum() <= 10, f"frame {i}: {(raw < 0).sum()} vertices inside: more than a toe's worth"
        # What the pipeline keeps: the few vertices left inside thin parts projected out.
        fixed, _, _ = resolve_penetration(
            blanket[i], body.vertices[i], body.faces, cfg.cloth.blender.collision_distance_m
        )
        sd = signed_distance(fixed, body.vertices[i], body.faces)
        assert sd.min() >= 0, f"frame {i}: a blanket vertex {-sd.min() * 1000:.2f} mm inside the body after projection"
        assert np.abs(sd).min() < shell + 0.005, f"frame {i}: the blanket should touch the body"
        assert (np.abs(sd) < shell + 0.02).mean() > 0.02, "the blanket should rest on the body, not float above it"
        box = (plan.bed.origin, plan.bed.axes, plan.bed_size, plan.bed_thickness)
        raw_bed = inside_box(blanket[i], *box)
        assert raw_bed.sum() <= 10, f"frame {i}: {raw_bed.sum()} blanket vertices inside the bed: the solver failed"
        fixed, _, _ = resolve_box(fixed, *box, cfg.cloth.blender.collision_distance_m)
        assert not inside_box(fixed, *box, margin=0.0).any(), f"frame {i}: blanket inside the bed after projection"
        assert signed_distance(fixed, body.vertices[i], body.faces).min() >= 0


def test_render_composites_only_where_the_blanket_is(draped):
    from blanketgen.blender.cycles import CyclesRenderer

    body, plan, blanket, E, cfg = draped
    K = Intrinsics(60.0, 60.0, 31.5, 55.5, 64, 112)
    cfg = cfg.with_overrides(**{"render.samples": 2, "render.subdivision_levels": 1})
    job = RenderJob(
        K, [body.faces], plan, (BlanketLook(0, plan.blanket_quads, (0.9, 0.1, 0.1)),), cfg.render, "blanket"
    )
    (rgba,) = CyclesRenderer().render(job, [RenderFrame(E[0], [body.vertices[0]], [blanket[0]])])
    a = rgba[..., 3]
    assert 0.05 < (a > 0).mean() < 0.9  # the blanket covers part of the frame
    photo = np.random.default_rng(0).integers(0, 256, (112, 64, 3), dtype=np.uint8)
    out = alpha_over(photo, rgba)
    changed = np.any(out != photo, axis=-1)
    assert not changed[a == 0].any()
    assert changed[a > 0.5].mean() > 0.95


@pytest.mark.parametrize(
    ("backend", "says"),
    [
        ("blender", "--device cuda:0: Cycles sees no such OptiX or CUDA GPU"),
        ("fast", "--device cuda:0: warp sees no CUDA GPU here"),
    ],
)
def test_asking_for_a_gpu_that_is_not_there_is_one_clear_line(tmp_path, backend, says):
    from blanketgen.cli import main

    from conftest import write_fixture

    write_fixture(tmp_path / "pw3d", n_frames=2, size=(32, 48))
    import subprocess
    import sys

    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "blanketgen.cli",
            "augment",
            "--pw3d-root",
            str(tmp_path / "pw3d"),
            "--out",
            str(tmp_path / "out"),
            "--device",
            "cuda:0",
            "--backend",
            backend,
            "--quiet",
        ],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )
    errors = [line for line in r.stderr.splitlines() if "error:" in line]
    assert r.returncode == 2 and len(errors) == 1, r.stderr[-1500:]
    assert says in errors[0] and "use --device cpu" in errors[0]
    assert (
        main(["augment", "--pw3d-root", str(tmp_path / "pw3d"), "--out", str(tmp_path / "o2"), "--device", "gpu"]) == 2
    )


def test_two_blankets_over_two_bodies_each_rest_on_their_own(anny_body):
    """--cover all in Blender: two people side by side, a blanket each, both bodies
    colliders for both blankets; every blanket ends on its person, none inside a body."""
    from blanketgen.blender.cloth import BlenderCloth
    from blanketgen.scene.placement import plan_scene_all

    n = 3
    poses = knee_bend_poses(32)[10 : 10 + n]
    a = anny_body.pose(poses, np.zeros(10), None, root_world=np.zeros((n, 3)))
    shift = np.array([0.9, 0.0, 0.0], np.float32)
    E = np.tile(look_at(np.array([0.45, 2.6, 0.45]), np.array([0.45, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])), (n, 1, 1))
    # 10 settling frames: with 6 the first blanket was still falling (27 mm above its person).
    cfg = BlanketGenConfig().with_overrides(**{"cloth.grid_quads": 20, "schedule.settle_frames": 10})
    people = [(a.vertices, a.joints), (a.vertices + shift, a.joints + shift)]
    plan, grids = plan_scene_all(people, E, cfg.scene, cfg.cloth.grid_quads)
    job = ClothJob(
        (Collider(0, people[0][0], a.faces), Collider(1, people[1][0], a.faces)),
        tuple(BlanketInit(k, g, plan.blanket_quads, cfg.scene.blanket_size_m) for k, g in enumerate(grids)),
        plan,
        cfg.cloth,
        cfg.schedule.settle_frames,
        fps=30.0,
    )
    out = BlenderCloth().simulate(job)
    assert out.shape == (n, 2, 21 * 21, 3) and np.isfinite(out).all()
    for k in range(2):
        body = people[k][0][-1]
        sd = signed_distance(out[-1, k], body, a.faces)
        assert np.abs(sd).min() < cfg.cloth.collider_thickness_m + 0.01, f"blanket {k} does not touch its person"
        assert (sd < -0.01).sum() <= 5
        across = out[-1, k].mean(0)[0]  # the people lie side by side along x, 0.9 m apart
        assert abs(across - body.mean(0)[0]) < abs(across - people[1 - k][0][-1].mean(0)[0])  # over its own person


@pytest.mark.parametrize("levels", [1, 2])
def test_the_numpy_subdivision_is_blenders_subdivision_surface(levels):
    """The raster backend subdivides the blanket itself: the same surface as Blender's
    Subdivision Surface modifier (limit surface, corners kept), vertex for vertex."""
    from blanketgen.blender import scene as bs
    from blanketgen.mesh.subdivision import subdivide_grid

    n = 6
    v, q = grid((1.0, 0.8), n)
    v[:, 2] = 0.1 * np.sin(3 * v[:, 0]) + 0.05 * np.random.default_rng(0).normal(size=len(v))
    bs.reset()
    o = bs.mesh_object("grid", v, q)
    m = o.modifiers.new("Subdivision", "SUBSURF")
    m.levels = m.render_levels = levels
    m.boundary_smooth = "PRESERVE_CORNERS"  # as blender.cycles sets it
    theirs = bs.evaluated_vertices(o).astype(np.float64)
    ours = subdivide_grid(v, n, levels)
    from scipy.spatial import cKDTree

    assert len(theirs) == len(ours)
    assert cKDTree(theirs).query(ours)[0].max() < 1e-5 and cKDTree(ours).query(theirs)[0].max() < 1e-5


def test_raster_matches_cycles_on_the_same_blanket(draped):
    """The gate of the fast path, small: the same draped blanket and body through Cycles and
    the raster backend. Alpha masks (alpha > 0.5) IoU >= 0.97; mean absolute colour
    difference on pixels both cover <= 0.10 per channel; the demo's source mode too."""
    pytest.importorskip("moderngl")
    from blanketgen.blender.cycles import CyclesRenderer
    from blanketgen.raster.renderer import RasterRenderer

    body, plan, blanket, E, cfg = draped
    K = Intrinsics(90.0, 90.0, 47.5, 83.5, 96, 168)
    cfg = cfg.with_overrides(**{"render.samples": 16})
    frame = [RenderFrame(E[-1], [body.vertices[-1]], [blanket[-1]])]
    for mode in ("blanket", "source"):
        job = RenderJob(
            K, [body.faces], plan, (BlanketLook(0, plan.blanket_quads, (0.8, 0.25, 0.35)),), cfg.render, mode
        )
        (cycles,) = CyclesRenderer().render(job, frame)
        (raster,) = RasterRenderer().render(job, frame)
        a, b = cycles[..., 3] > 0.5, raster[..., 3] > 0.5
        both = a & b
        assert both.sum() > 500
        if mode == "blanket":
            assert both.sum() / (a | b).sum() >= 0.97
        diff = np.abs(cycles[..., :3] - raster[..., :3])[both].mean(0)
        assert (diff <= 0.10).all(), (mode, diff)
