"""One contract for every registered cloth backend (simulate.registry): the same small job
through each, judged by checks that share no code with the solvers' contact handling:
the winding-number inside test (mesh.inside), nearest body vertices from scipy's KD
tree, and the bed's cuboid written out here from its corners; a pillow (a static prop)
checked by the winding-number test and brute-force triangle distances."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from blanketgen.config import BlanketGenConfig, ClothConfig
from blanketgen.mesh.grid import grid
from blanketgen.mesh.inside import distance_to_mesh, inside
from blanketgen.mesh.subdivision import grid_size, grid_triangles, subdivide_grid
from blanketgen.plugins import registered
from blanketgen.runner.demo import knee_bend_poses, look_at
from blanketgen.scene.placement import plan_scene
from blanketgen.scene.props import pillow
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider
from blanketgen.simulate.registry import make_cloth
from blanketgen.synth.blankets import VERTEX_DRAG_N_S_M, VERTEX_MASS_KG

pytestmark = pytest.mark.slow

FRAMES = 4


def knee_job(anny_body, grid_quads: int) -> tuple[ClothJob, BlanketGenConfig]:
    poses = knee_bend_poses(32)[10 : 10 + FRAMES]
    body = anny_body.pose(poses, np.zeros(10), None, root_world=np.zeros((FRAMES, 3)))
    E = np.tile(look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (FRAMES, 1, 1))
    # The default blanket's mass and drag per vertex on this grid, as the synth presets spread
    # them (synth.blankets): the cloth these contracts were set for, whatever the grid.
    per_area = (grid_quads + 1) ** 2 / np.prod(BlanketGenConfig().scene.blanket_size_m)
    cloth = {
        "cloth.mass_per_area_kg_m2": VERTEX_MASS_KG * per_area,
        "cloth.air_damping_n_s_m3": VERTEX_DRAG_N_S_M * per_area,
    }
    cfg = BlanketGenConfig().with_overrides(**{"cloth.grid_quads": grid_quads, "schedule.settle_frames": 40, **cloth})
    plan = plan_scene(body.vertices, body.joints, E, cfg.scene, cfg.cloth.grid_quads)
    # the body's face parts, as the runner hands them on: they mark the hands and feet
    return ClothJob(
        (Collider(0, body.vertices, body.faces, body.face_parts),),
        (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads, cfg.scene.blanket_size_m),),
        plan,
        cfg.cloth,
        cfg.schedule.settle_frames,
        fps=30.0,
    ), cfg


@pytest.fixture(scope="module")
def job(anny_body):
    # A 45 x 45 grid (vertices 3-4 cm apart), 40 settling frames: Blender's blanket, held up by
    # the body's friction, needs that long for its lowest vertices to reach the bed.
    return knee_job(anny_body, 45)


@pytest.fixture(scope="module", params=sorted(registered("cloth")))
def draped(request, job):
    j, _ = job
    return request.param, make_cloth(request.param).simulate(j)


def _bed_local(points, plan):
    """Coordinates along the bed's length, width and normal, from its top face's centre."""
    return (np.asarray(points) - plan.bed.origin) @ np.asarray(plan.bed.axes).T


def test_every_video_frame_comes_back_finite(draped, job):
    name, out = draped
    j, _ = job
    assert out.shape == (FRAMES, 1, len(j.blankets[0].rest_vertices), 3), name
    assert np.isfinite(out).all(), name


def test_the_blanket_rests_on_the_body_and_never_inside_it_beyond_the_tolerance(draped, job):
    name, out = draped
    j, cfg = job
    c = j.colliders[0]
    for k in range(FRAMES):
        body = c.vertices[(k + 1) * j.substeps - 1]
        b = out[k, 0]
        ins = inside(b, body, c.faces)
        gap = cKDTree(body).query(b)[0]
        # A toe's worth of vertices may poke in; quality control projects those out.
        assert ins.sum() <= 10, f"{name} frame {k}: {ins.sum()} vertices inside the body"
        assert gap[ins].max(initial=0.0) < cfg.qc.max_penetration_m, (
            f"{name} frame {k}: a vertex deeper than the QC cut"
        )
        # Resting on it: vertices within the collider shell (+ 1 cm, the body's vertex spacing).
        near = gap < cfg.cloth.collider_thickness_m + 0.01
        assert near.sum() >= 3, f"{name} frame {k}: only {near.sum()} vertices touch the body"


def test_the_blanket_reaches_the_bed_and_never_enters_it_beyond_the_tolerance(draped, job):
    name, out = draped
    j, cfg = job
    plan = j.plan
    L, W = plan.bed_size
    for k in range(FRAMES):
        u, w, n = _bed_local(out[k, 0], plan).T
        depth = np.minimum.reduce(
            [n, plan.bed_thickness - n, L / 2 - np.abs(u), W / 2 - np.abs(w)]
        )  # to the nearest face
        # Draped over the mattress's square edge, a row of vertices may sink into the corner
        # (Blender's: 64 vertices, up to 11 mm, after 40 settling frames); none may pass the
        # shell the solver keeps around colliders, and QC projects them out.
        assert depth.max() < cfg.cloth.collider_thickness_m, (
            f"{name} frame {k}: a vertex {depth.max() * 1000:.1f} mm inside the bed"
        )
        over = (np.abs(u) < L / 2) & (np.abs(w) < W / 2)
        on_bed = over & (n > -(cfg.cloth.collider_thickness_m + 0.01))
        assert on_bed.sum() >= 1, (
            f"{name} frame {k}: the blanket does not reach the bed ({on_bed.sum()} vertices on it)"
        )


def test_newton_keeps_the_blanket_off_the_hands_and_feet_that_poked_through_it(draped, job):
    """VBD keeps the blanket's vertices, not its triangles, off the body: toes thinner than the
    vertex spacing poked through between them. The hands and feet are a second, inflated
    shape (newton.settings.EXTREMITY_MARGIN_M): every vertex stays 20 mm or more from them, by
    brute-force triangle distance (22.7 mm measured; 7.1 mm without the second shape)."""
    name, out = draped
    if name != "newton":
        pytest.skip("only newton's contact is vertex-only")
    j, _ = job
    c = j.colliders[0]
    for k in range(FRAMES):
        gap = distance_to_mesh(out[k, 0], c.vertices[(k + 1) * j.substeps - 1], c.faces[c.thin])
        assert gap.min() > 0.020, f"frame {k}: a vertex {gap.min() * 1000:.1f} mm from a hand or foot"


def _surface_along(points: np.ndarray, triangles: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the line through each point along the bed's normal (axes' third row) crosses the
    triangles: per point, the normal coordinate of a crossing toward the camera (smaller) and
    of one toward the bed (larger), NaN where there is none. Barycentric tests in the bed's plane,
    candidates from a KD tree of triangle centres, written out here: no product code casts rays."""
    pts, tri = np.asarray(points) @ axes.T, np.asarray(triangles) @ axes.T  # (u, w, n)
    centre = tri[:, :, :2].mean(1)
    reach = float(np.linalg.norm(tri[:, :, :2] - centre[:, None], axis=-1).max())
    cand = cKDTree(centre).query_ball_point(pts[:, :2], reach)
    pi = np.repeat(np.arange(len(pts)), [len(c) for c in cand])
    ti = np.concatenate([np.asarray(c, dtype=np.int64) for c in cand]) if len(pi) else np.zeros(0, np.int64)
    a, b, c = tri[ti, 0], tri[ti, 1], tri[ti, 2]
    e1, e2, d = b[:, :2] - a[:, :2], c[:, :2] - a[:, :2], pts[pi, :2] - a[:, :2]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-14
    safe = np.where(ok, det, 1.0)
    s1 = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / safe
    s2 = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / safe
    hit = ok & (s1 >= 0) & (s2 >= 0) & (s1 + s2 <= 1)
    depth = a[:, 2] + s1 * (b[:, 2] - a[:, 2]) + s2 * (c[:, 2] - a[:, 2])
    above, below = np.full(len(pts), np.nan), np.full(len(pts), np.nan)
    toward_camera = hit & (depth < pts[pi, 2])
    toward_bed = hit & (depth > pts[pi, 2])
    np.fmin.at(above, pi[toward_camera], depth[toward_camera])  # any crossing will do; fmin ignores the NaN start
    np.fmin.at(below, pi[toward_bed], depth[toward_bed])
    return above, below


@pytest.mark.parametrize("name", sorted(registered("cloth")))
def test_no_toe_or_finger_stands_out_through_a_coarse_blanket(name, anny_body):
    """On the synth preset's coarse 30 x 30 grid (cells 6.3 x 5 cm, wider than a toe), every
    hand or foot vertex that has the blanket beneath it (toward the bed) has it above it too
    (toward the camera), on the render-time subdivided surface: none sticks out through it.
    newton's toes stood out through the middle of a triangle on 798-1031 vertices a frame
    with a fixed 15 mm inflation; the feet's inflation now follows the cell size
    (newton.settings.feet_margin)."""
    j, cfg = knee_job(anny_body, 30)
    out = make_cloth(name).simulate(j)
    c = j.colliders[0]
    ends = np.unique(c.faces[c.thin].ravel())
    axes = np.asarray(j.plan.bed.axes, dtype=np.float64)  # its normal points from the camera toward the bed
    g = grid_size(out.shape[2])
    levels = cfg.render.subdivision_levels
    for k in range(FRAMES):
        tips = c.vertices[(k + 1) * j.substeps - 1][ends].astype(np.float64)
        surface = subdivide_grid(out[k, 0], g, levels)[grid_triangles(g * 2**levels)]
        over, under = _surface_along(tips, surface, axes)
        above, below = ~np.isnan(over), ~np.isnan(under)
        out_through = below & ~above
        # The knee bend's blanket is drawn over both feet and hands: most lie under it.
        assert above.mean() > 0.5, f"{name} frame {k}: the blanket covers only {above.mean():.0%} of the hands and feet"
        assert not out_through.any(), (
            f"{name} frame {k}: {out_through.sum()} hand or foot vertices stand out through the blanket"
        )


@pytest.mark.parametrize("name", sorted(registered("cloth")))
def test_the_blanket_lies_on_a_pillow_and_never_enters_it(name, job):
    """A 0.8 m square of cloth dropped on a pillow in the middle of the bed (a static prop,
    as a synthetic scene's pillow is); the body lies 5 m away."""
    j, cfg = job
    plan = j.plan
    cushion = pillow(plan.bed.origin, plan.bed.axes[0], -plan.normal, (0.35, 0.6, 0.1))
    local, quads = grid((0.8, 0.8), 16)
    rest = plan.bed.to_world(local + np.array([0.0, 0.0, -0.15]))  # 5 cm over the pillow's top
    far = tuple(
        Collider(c.subject, c.vertices + np.float32(5.0) * plan.bed.axes[1].astype(np.float32), c.faces)
        for c in j.colliders
    )
    drop = ClothJob(
        far,
        (BlanketInit(0, rest, quads, j.blankets[0].size_m),),
        replace(plan, props=(cushion,)),
        j.settings,
        settle_frames=20,
        fps=j.fps,
    )
    out = make_cloth(name).simulate(drop)
    for k in range(FRAMES):
        b = out[k, 0]
        ins = inside(b, cushion.vertices, cushion.triangles)
        assert not ins.any(), f"{name} frame {k}: {ins.sum()} vertices inside the pillow"
        gap = distance_to_mesh(b, cushion.vertices, cushion.triangles)
        on = gap < cfg.cloth.collider_thickness_m + 0.01
        assert on.sum() >= 3, (
            f"{name} frame {k}: only {on.sum()} vertices on the pillow (nearest {gap.min() * 1000:.0f} mm)"
        )


def test_the_solver_stops_when_the_callback_says_so(job):
    j, _ = job
    for name in sorted(registered("cloth")):
        seen: list[int] = []

        def on_frame(i: int, blankets: np.ndarray, seen=seen) -> bool:
            seen.append(i)
            assert blankets.shape == (1, len(j.blankets[0].rest_vertices), 3)
            return i < 1

        short = ClothJob(j.colliders, j.blankets, j.plan, j.settings, settle_frames=2, fps=j.fps)
        out = make_cloth(name).simulate(short, on_frame)
        assert seen == [0, 1], f"{name}: called for {seen}"
        assert len(out) == 1, f"{name}: returned {len(out)} frames, the stopping one included"


def test_the_same_job_on_cpu_gives_the_same_bytes(job):
    j, _ = job
    short = ClothJob(j.colliders, j.blankets, j.plan, j.settings, settle_frames=2, fps=j.fps)
    for name in sorted(registered("cloth")):
        first, again = (make_cloth(name).simulate(short) for _ in range(2))
        assert again.tobytes() == first.tobytes(), f"{name}: max difference {np.abs(again - first).max()} m"


def test_batched_segments_each_come_out_as_if_simulated_alone(job):
    """cloth.backend newton batches segments as worlds of one model (for GPUs): every world
    gives its segment's own bytes, and one stopping early stops only itself."""
    pytest.importorskip("newton")
    from blanketgen.newton.cloth import NewtonCloth

    j, _ = job
    short = ClothJob(j.colliders, j.blankets, j.plan, j.settings, settle_frames=2, fps=j.fps)
    shifted = ClothJob(
        tuple(Collider(c.subject, c.vertices + np.float32(0.3), c.faces) for c in j.colliders),
        tuple(BlanketInit(b.subject, b.rest_vertices + 0.3, b.quads, b.size_m) for b in j.blankets),
        j.plan,
        j.settings,
        settle_frames=2,
        fps=j.fps,
    )
    sim = NewtonCloth()
    alone = [sim.simulate(short), sim.simulate(shifted, lambda i, v: i < 1)]
    batched = sim.simulate_batch([short, shifted], [None, lambda i, v: i < 1])
    assert [len(b) for b in batched] == [FRAMES, 1]
    for a, b in zip(alone, batched, strict=True):
        assert a.tobytes() == b.tobytes(), f"max difference {np.abs(a - b).max()} m"


def test_newtons_threaded_particle_solve_gives_the_bytes_of_one_thread(job, monkeypatch):
    """cloth.newton.cpu_threads slices each colour's solve over threads: the particles of a colour
    are independent, so any thread count gives the same blanket, byte for byte."""
    pytest.importorskip("newton")
    from blanketgen.newton import threads
    from blanketgen.newton.cloth import NewtonCloth

    monkeypatch.setattr(threads, "MIN_SLICE", 8)  # slice even this small grid's colours
    slices = []

    class Counted(threads.ThreadPoolExecutor):
        def submit(self, *args, **kwargs):
            slices.append(kwargs["dim"])
            return super().submit(*args, **kwargs)

    monkeypatch.setattr(threads, "ThreadPoolExecutor", Counted)
    j, _ = job
    runs = {
        n: NewtonCloth().simulate(
            ClothJob(
                j.colliders,
                j.blankets,
                j.plan,
                j.settings.model_copy(update={"newton": j.settings.newton.model_copy(update={"cpu_threads": n})}),
                settle_frames=2,
                fps=j.fps,
            )
        )
        for n in (1, 3)
    }
    assert slices and len(slices) % 3 == 0  # the 3-thread run sliced every colour's solve in three
    assert runs[1].tobytes() == runs[3].tobytes()


def test_asking_newton_for_a_gpu_that_is_not_there_is_a_device_error():
    pytest.importorskip("newton")
    import warp

    from blanketgen.device import DeviceError
    from blanketgen.newton.cloth import NewtonCloth

    if warp.is_cuda_available():
        pytest.skip("this machine has a CUDA GPU")
    with pytest.raises(DeviceError, match=r"--device cuda:0: warp sees no CUDA GPU here; use --device cpu"):
        NewtonCloth("cuda:0").simulate_batch([])


def test_newton_takes_the_physical_cloth_settings_in_its_own_units(job):
    """The default cloth, as newton's model holds it: membrane ke = ka 1e4 N/m, edge_ke 1,
    Coulomb mu 0.25 on every shape and soft contact, and the default blanket's 57.76 kg
    (0.01 kg on each of 76 x 76 vertices) shared by the 46 x 46 vertices of this grid."""
    pytest.importorskip("newton")
    from blanketgen.newton.cloth import _warp
    from blanketgen.newton.worlds import Worlds

    knee, _ = job
    default = ClothConfig()  # the job's own cloth is per vertex as the synth presets' (knee_job)
    cloth = knee.settings.model_copy(
        update={"mass_per_area_kg_m2": default.mass_per_area_kg_m2, "air_damping_n_s_m3": default.air_damping_n_s_m3}
    )
    j = ClothJob(knee.colliders, knee.blankets, knee.plan, cloth, knee.settle_frames, fps=knee.fps)
    wp, newton = _warp("cpu")
    with wp.ScopedDevice("cpu"):
        model = Worlds(wp, newton, [j]).solver.model
    tri = model.tri_materials.numpy()
    assert (tri[:, 0] == 1e4).all() and (tri[:, 1] == 1e4).all()
    assert (model.edge_bending_properties.numpy()[:, 0] == 1.0).all()
    assert (model.shape_material_mu.numpy() == np.float32(0.25)).all() and model.soft_contact_mu == 0.25
    assert model.particle_mass.numpy() == pytest.approx(np.full(46 * 46, 57.76 / 46**2), rel=1e-6)
    heavier = ClothJob(
        j.colliders,
        j.blankets,
        j.plan,
        j.settings.model_copy(update={"mass_per_area_kg_m2": 2 * j.settings.mass_per_area_kg_m2}),
        j.settle_frames,
        fps=j.fps,
    )
    with wp.ScopedDevice("cpu"):
        assert Worlds(wp, newton, [heavier]).solver.model.particle_mass.numpy() == pytest.approx(
            np.full(46 * 46, 2 * 57.76 / 46**2), rel=1e-6
        )


def test_segments_whose_model_wide_settings_differ_are_not_batched(job):
    """A newton model takes its contact, friction and step settings from its first world:
    segments that differ there are named, not silently given segment 0's."""
    pytest.importorskip("newton")
    from blanketgen.newton.cloth import NewtonCloth

    j, _ = job
    assert NewtonCloth.batch_conflict([j, j]) is None
    heavier = ClothJob(
        j.colliders,
        j.blankets,
        j.plan,
        j.settings.model_copy(update={"mass_per_area_kg_m2": 100.0}),
        j.settle_frames,
        fps=j.fps,
    )
    assert NewtonCloth.batch_conflict([j, heavier]) is None  # vertex mass is per world
    for field, value in (
        ("friction", 0.5),
        ("newton.contact_ke", 1e4),
        ("collider_thickness_m", 0.01),
        ("newton.iterations", 2),
    ):
        other = ClothJob(
            j.colliders, j.blankets, j.plan, _updated(j.settings, field, value), j.settle_frames, fps=j.fps
        )
        assert f"cloth.{field}" in (NewtonCloth.batch_conflict([j, other]) or ""), field
    faster = ClothJob(j.colliders, j.blankets, j.plan, j.settings, j.settle_frames, fps=60.0)
    assert "sample rate" in (NewtonCloth.batch_conflict([j, faster]) or "")
    with pytest.raises(ValueError, match="cloth.friction"):
        NewtonCloth().simulate_batch(
            [
                j,
                ClothJob(
                    j.colliders,
                    j.blankets,
                    j.plan,
                    j.settings.model_copy(update={"friction": 0.5}),
                    j.settle_frames,
                    fps=j.fps,
                ),
            ]
        )


def _sliding(j, samples: int = FRAMES, step_m: float = 0.1):
    """The job's first pose held still and slid ``step_m`` further along the bed each sample
    (0.1 m a frame: a walking foot's speed)."""
    c = j.colliders[0]
    along = np.asarray(j.plan.bed.axes[0], dtype=np.float32)
    moved = c.vertices[:1] + (step_m * np.arange(samples, dtype=np.float32))[:, None, None] * along
    return Collider(c.subject, moved.astype(np.float32), c.faces, c.parts)


def _updated(settings, dotted: str, value):
    """The cloth settings with one field (``newton.iterations``: of a backend's sub-section) changed."""
    *parent, leaf = dotted.split(".")
    if parent:
        return settings.model_copy(update={parent[0]: getattr(settings, parent[0]).model_copy(update={leaf: value})})
    return settings.model_copy(update={leaf: value})


def _with(j, collider, **newton):
    return ClothJob(
        (collider,),
        j.blankets,
        j.plan,
        j.settings.model_copy(update={"newton": j.settings.newton.model_copy(update=newton)}),
        settle_frames=2,
        fps=j.fps,
    )


def test_newton_steps_follow_the_fastest_body_and_only_equal_steps_batch(job):
    """A walking foot moves ~100 mm a frame: 24 steps of one iteration let it drag the blanket
    to 1.6x its length (config.NewtonClothConfig.max_body_step_m), so such a segment takes a
    whole multiple of the steps, capped at 4x; and it is not batched with a slower one."""
    from blanketgen.newton.settings import MAX_STEP_MULTIPLE, batch_conflict, steps_per_sample

    j, _ = job
    c, sliding = j.colliders[0], _sliding(j)
    assert j.settings.newton.steps_per_frame == 24 and j.settings.newton.max_body_step_m == 0.0025
    assert steps_per_sample(_with(j, c)) == 24  # the knee bend's own knee moves less than 24 x 2.5 mm a frame
    assert steps_per_sample(_with(j, sliding)) == 48  # 100 mm at 2.5 mm a step: 40 steps, made a multiple of 24
    assert steps_per_sample(_with(j, sliding, max_body_step_m=0.0015)) == 72
    assert steps_per_sample(_with(j, sliding, max_body_step_m=0.0001)) == 24 * MAX_STEP_MULTIPLE == 96  # capped
    assert steps_per_sample(_with(j, sliding, max_body_step_m=0.0)) == 24  # the limit off
    # Two samples a frame (60 Hz poses), 50 mm apart: 12 base steps a sample, 2 x 12 to keep 2.5 mm.
    sixty = ClothJob(
        (_sliding(j, 2 * FRAMES, 0.05),), j.blankets, j.plan, j.settings, settle_frames=2, fps=j.fps, substeps=2
    )
    assert steps_per_sample(sixty) == 24
    assert batch_conflict([_with(j, sliding), _with(j, sliding)]) is None
    assert batch_conflict([_with(j, sliding), _with(j, sliding, max_body_step_m=0.003)]) is None  # other limit, same 48
    assert "48 solver steps" in (batch_conflict([_with(j, c), _with(j, sliding)]) or "")
    late = ClothJob((sliding,), j.blankets, j.plan, j.settings, settle_frames=3, fps=j.fps)
    assert "3 settling frames" in (batch_conflict([_with(j, sliding), late]) or "")  # they settle together


def test_newton_simulates_with_the_steps_the_bodies_speed_asks_for(job):
    pytest.importorskip("newton")
    from blanketgen.newton.cloth import NewtonCloth

    j, _ = job
    sliding = _sliding(j)
    import newton

    sim = NewtonCloth()
    solver = newton.solvers.SolverVBD
    plain = solver.step
    dts: list[float] = []

    def counted(self, *args):
        dts.append(args[-1])
        return plain(self, *args)

    solver.step = counted  # type: ignore[method-assign]
    try:
        adaptive = sim.simulate(_with(j, sliding))
    finally:
        solver.step = plain  # type: ignore[method-assign]
    # Two settling frames and the first (still) sample at the base 24 steps; each sample the
    # body moves 0.1 m into at 48 (100 mm at 2.5 mm a step: 40, made a multiple of 24).
    assert len(dts) == 3 * 24 + (FRAMES - 1) * 48
    assert dts[0] == pytest.approx(1 / (j.fps * 24)) and dts[-1] == pytest.approx(1 / (j.fps * 48))
    assert adaptive.tobytes() != sim.simulate(_with(j, sliding, steps_per_frame=48, max_body_step_m=0.0)).tobytes()
    assert adaptive.tobytes() != sim.simulate(_with(j, sliding, max_body_step_m=0.0)).tobytes()
