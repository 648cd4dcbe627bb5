"""The levers on newton's CPU cloth time, each against today's settings in one process.

    .venv/bin/python benchmarks/cloth_levers.py [--frames 10] [--settle 6]

One 75 x 75 blanket over anny's knee bend with 60 Hz body samples (cloth_settings.knee_job).
Printed, per lever: seconds per simulated frame and the ratio to the baseline (run first and
last, the better of the two kept: the machine is noisy), how far its blanket ends from the
baseline's (mean and p99 over the written frames), and the stretch of its quad edges against
their rest lengths (p99, max: quality control cuts at cloth.qc.max_stretch). Then where the
baseline's time goes, per warp kernel, and the blanket's vertex speeds over the settling
frames (is it at rest before the motion starts?).

Levers: fewer solver steps a frame (cloth.newton.steps_per_frame), steps traded for
iterations, one thread instead of every core (cloth.newton.cpu_threads), newton's tiled particle solve, settling at the base steps rather than at a fast
segment's multiple, and two threads launching one colour's kernels (warp's CPU launches: do
they release the GIL?). Then newton's other cloth solvers, XPBD and Style3D, on the same model
(OTHER_SOLVERS; ``--solvers-only``: only those, and VBD on one thread as they run, against the baseline), with the share of blanket
vertices inside the body (winding number) at the last written frame and at the worst.
"""

from __future__ import annotations

import argparse
import collections
import os
import threading
import time
import types

import numpy as np
import warp as wp

from blanketgen.config import BlanketGenConfig
from blanketgen.mesh.inside import inside
from blanketgen.newton import cloth as newton_cloth
from blanketgen.newton.cloth import NewtonCloth
from blanketgen.newton.settings import base_steps
from blanketgen.newton.worlds import Worlds
from cloth_settings import knee_job

LEVERS = {
    "16 steps a frame": {"cloth.newton.steps_per_frame": 16},
    "12 steps a frame": {"cloth.newton.steps_per_frame": 12},
    "8 steps, 2 iterations": {"cloth.newton.steps_per_frame": 8, "cloth.newton.iterations": 2},
    "one thread": {"cloth.newton.cpu_threads": 1},  # the baseline slices over every core
}


def stretch(job, v: np.ndarray) -> np.ndarray:
    """Every frame's quad-edge lengths over their rest lengths (T, E)."""
    init = job.blankets[0]
    q, rest_v = np.asarray(init.quads), np.asarray(init.rest_vertices)
    e = np.concatenate([q[:, [0, 1]], q[:, [1, 2]], q[:, [2, 3]], q[:, [3, 0]]])
    rest = np.linalg.norm(rest_v[e[:, 0]] - rest_v[e[:, 1]], axis=1)
    return np.linalg.norm(v[:, e[:, 0]] - v[:, e[:, 1]], axis=-1) / rest


def run(cfg: BlanketGenConfig, frames: int, settle: int) -> tuple[float, np.ndarray, object]:
    job = knee_job(cfg, frames, settle)
    t = time.perf_counter()
    out = NewtonCloth().simulate(job)
    return (time.perf_counter() - t) / (frames + settle), out[:, 0], job


# newton's other cloth solvers on the same model (blanket, bodies, bed, masses, steps): XPBD sees
# the blanket as springs along every triangle edge plus dihedral bending (it has no triangle
# element); Style3D as anisotropic triangle membranes (weft, warp, shear) plus bending, solved by
# projective dynamics with PCG. Both take particle-shape contacts from the collision pipeline
# (the moving body meshes carry their vertex velocities). XPBD's solve is Jacobi: springs as stiff
# as VBD's membrane diverge, so its springs are the stiffest that hold at the steps given.
# Style3D's weft/warp are VBD's stiffness scaled (for a uniaxial strain VBD's StVK membrane,
# mu = lambda = ke, is 3x as stiff as Style3D's weft term at the same ke), its shear VBD's.
OTHER_SOLVERS: dict[str, tuple[str, dict]] = {
    "XPBD, springs 0.03 ke": ("xpbd", {"iterations": 1, "spring_scale": 0.03, "plain_extremities": True}),
    "XPBD 2x steps, 0.1 ke": (
        "xpbd",
        {"iterations": 1, "spring_scale": 0.1, "steps_per_frame": 48, "plain_extremities": True},
    ),
    "Style3D, 1 x 10 PCG": ("style3d", {"iterations": 1, "linear_iterations": 10, "stretch_scale": 0.5}),
    "Style3D, 3 x 20 PCG": ("style3d", {"iterations": 3, "linear_iterations": 20, "stretch_scale": 0.5}),
}


def _panel(rest: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """The flat blanket's vertices in its own plane (V, 2), the triangles counter-clockwise:
    Style3D's rest shape ("panel"; it drops triangles of negative panel area)."""
    c = rest - rest.mean(axis=0)
    uv = c @ np.linalg.svd(c, full_matrices=False)[2][:2].T
    a, b, d = uv[tris[:, 0]], uv[tris[:, 1]], uv[tris[:, 2]]
    area = (b - a)[:, 0] * (d - a)[:, 1] - (b - a)[:, 1] * (d - a)[:, 0]
    return uv * np.array([1.0, 1.0 if area.sum() > 0 else -1.0])


def other_solver(cfg: BlanketGenConfig, frames: int, settle: int, kind: str, p: dict):
    """``run`` with newton.worlds' model built for, and stepped by, SolverXPBD or SolverStyle3D
    instead of SolverVBD (the same blanket, bodies, bed, masses and steps)."""
    import newton
    from newton.solvers import style3d

    if "steps_per_frame" in p:
        cfg = cfg.with_overrides(**{"cloth.newton.steps_per_frame": p["steps_per_frame"]})

    class Builder(newton.ModelBuilder):  # type: ignore[misc, valid-type]
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            if kind == "style3d":
                newton.solvers.SolverStyle3D.register_custom_attributes(self)

        def add_cloth_mesh(self, *, vertices, indices, tri_ke, edge_ke, particle_radius, **k):
            if kind == "xpbd":
                ke = p["spring_scale"] * tri_ke
                return super().add_cloth_mesh(
                    **k,
                    vertices=vertices,
                    indices=indices,
                    tri_ke=tri_ke,
                    edge_ke=edge_ke,
                    particle_radius=particle_radius,
                    add_springs=True,
                    spring_ke=ke,
                    spring_kd=0.0,
                )
            ke = p["stretch_scale"] * tri_ke
            return style3d.add_cloth_mesh(
                self,
                pos=k["pos"],
                rot=k["rot"],
                vel=k["vel"],
                vertices=vertices,
                indices=indices,
                density=1.0,  # newton.worlds sets the masses after finalize()
                panel_verts=_panel(np.array([list(v) for v in vertices]), np.reshape(indices, (-1, 3))).tolist(),
                tri_aniso_ke=newton_vec3(ke, ke, tri_ke),
                edge_aniso_ke=newton_vec3(edge_ke, edge_ke, edge_ke),
                particle_radius=particle_radius,
            )

    def newton_vec3(*x: float):
        return wp.vec3(*map(float, x))

    class Swapped:
        """SolverVBD's place in newton.worlds: the collision pipeline run before every step."""

        def __init__(self, model, *, iterations, collision_pipeline, **_):
            self.model, self.pipeline = model, collision_pipeline
            self.contacts = collision_pipeline.contacts()
            if kind == "xpbd":
                self.inner = newton.solvers.SolverXPBD(model, iterations=p["iterations"])
                model.particle_grid = None  # no particle-particle contact (see step)
                if p.get("plain_extremities"):  # XPBD ignores a shape's margin: the inflated hands and
                    flags = model.shape_flags.numpy()  # feet are a second copy of their surface
                    flags[model.shape_margin.numpy() > 0.0] &= ~int(newton.ShapeFlags.COLLIDE_PARTICLES)
                    model.shape_flags.assign(flags)
            else:
                config = newton.solvers.SolverStyle3D.Config(
                    iterations=p["iterations"], linear_iterations=p["linear_iterations"]
                )
                self.inner = newton.solvers.SolverStyle3D(model, config=config)

        def step(self, state, nxt, control, _contacts, dt):
            self.pipeline.collide(state, self.contacts)
            r = self.model.particle_max_radius
            if kind == "xpbd":  # XPBD's particle-particle contact would push the grid's own neighbours apart
                self.model.particle_max_radius = 0.0
            try:
                self.inner.step(state, nxt, control, self.contacts, dt)
            finally:
                self.model.particle_max_radius = r

    proxy = types.SimpleNamespace(
        ModelBuilder=Builder,
        Mesh=newton.Mesh,
        CollisionPipeline=newton.CollisionPipeline,
        solvers=types.SimpleNamespace(SolverVBD=Swapped),
    )
    plain = newton_cloth.Worlds
    newton_cloth.Worlds = lambda wp_, _newton, jobs: Worlds(wp_, proxy, jobs)  # type: ignore[assignment, misc]
    try:
        return run(cfg, frames, settle)
    finally:
        newton_cloth.Worlds = plain


def inside_share(job, v: np.ndarray) -> tuple[float, float]:
    """The share of blanket vertices inside the body (winding number, mesh.inside) at the last
    written frame, and the most in any written frame."""
    body = job.colliders[0]
    shares = [
        float(inside(v[k], body.vertices[k * job.substeps + job.substeps - 1], np.asarray(body.faces)).mean())
        for k in range(len(v))
    ]
    return shares[-1], max(shares)


def tiled(cfg: BlanketGenConfig, frames: int, settle: int):
    """The baseline with newton's tiled particle solve (built for GPUs) switched on."""
    import newton

    plain = newton.solvers.SolverVBD

    class Tiled(plain):  # type: ignore[misc, valid-type]
        def __init__(self, *a, **k):
            super().__init__(*a, **{**k, "particle_enable_tile_solve": True})

    newton.solvers.SolverVBD = Tiled
    try:
        return run(cfg, frames, settle)
    finally:
        newton.solvers.SolverVBD = plain


def settle_lever(frames: int) -> tuple[float, float, float]:
    """A segment whose bodies ask for 2x the steps (max_body_step_m lowered on the knee bend to
    stand in for a walking foot), 24 settling frames: seconds per simulated frame settling at
    the base steps (today) and at the motion's steps (before), and the blankets' mean distance (mm)."""
    plain = knee_job(BlanketGenConfig().with_overrides(**{"cloth.backend": "newton"}), frames, 24)
    limit = plain.furthest_move_m / (1.5 * base_steps(plain))  # the knee bend then asks for 2x the steps
    cfg = BlanketGenConfig().with_overrides(**{"cloth.backend": "newton", "cloth.newton.max_body_step_m": limit})
    job = knee_job(cfg, frames, 24)
    assert newton_cloth.steps_per_sample(job) == 2 * base_steps(job)
    times: dict[str, list[float]] = {"base": [], "motion": []}
    outs = {}
    for order in (("base", "motion"), ("motion", "base")):
        for name in order:
            if name == "motion":  # the rule before: the segment's steps from the first settling step
                newton_cloth.base_steps = newton_cloth.steps_per_sample  # type: ignore[assignment]
            try:
                t = time.perf_counter()
                outs[name] = NewtonCloth().simulate(job)
                times[name].append((time.perf_counter() - t) / (frames + 24))
            finally:
                newton_cloth.base_steps = base_steps
    d = np.linalg.norm(outs["base"] - outs["motion"], axis=-1).mean() * 1000
    return min(times["base"]), min(times["motion"]), float(d)


def kernel_profile(cfg: BlanketGenConfig, frames: int, settle: int) -> list[tuple[str, float, int]]:
    """Seconds per warp kernel over one baseline run (CPU launches return when done)."""
    total: collections.Counter = collections.Counter()
    count: collections.Counter = collections.Counter()
    launch = wp.launch

    def timed(kernel, *a, **k):
        t = time.perf_counter()
        r = launch(kernel, *a, **k)
        key = getattr(kernel, "key", str(kernel))
        total[key] += time.perf_counter() - t
        count[key] += 1
        return r

    wp.launch = timed
    try:
        run(cfg, frames, settle)
    finally:
        wp.launch = launch
    return [(k, v, count[k]) for k, v in total.most_common(6)]


def settle_speeds(cfg: BlanketGenConfig, settle: int) -> np.ndarray:
    """The blanket's vertex speed percentiles (50, 99, 100) at the end of every settling body sample."""
    trace: list[np.ndarray] = []
    plain = newton_cloth._run

    def traced(worlds, callbacks):
        step = worlds.solver.step

        def recorded(state, nxt, *a):
            step(state, nxt, *a)
            trace.append(np.percentile(np.linalg.norm(nxt.particle_qd.numpy(), axis=1), [50, 99, 100]))

        worlds.solver.step = recorded
        return plain(worlds, callbacks)

    newton_cloth._run = traced
    try:
        job = knee_job(cfg, 1, settle)
        NewtonCloth().simulate(job)
    finally:
        newton_cloth._run = plain
    per_sample = newton_cloth.steps_per_sample(job)
    return np.array(trace)[per_sample - 1 :: per_sample][: settle * job.substeps]


def gil_released() -> tuple[float, float]:
    """CPU seconds over wall seconds of two threads launching a heavy warp kernel at once (> 1: in parallel)."""

    @wp.kernel
    def heavy(a: wp.array(dtype=float)):  # type: ignore[valid-type]
        i = wp.tid()
        x = a[i]
        for _ in range(20000):
            x = wp.sin(x) + 1.0
        a[i] = x

    arrays = [wp.zeros(1000, dtype=float, device="cpu") for _ in range(2)]
    wp.launch(heavy, dim=1000, inputs=[arrays[0]], device="cpu")
    t0, w = os.times(), time.perf_counter()
    threads = [
        threading.Thread(target=wp.launch, args=(heavy,), kwargs={"dim": 1000, "inputs": [a], "device": "cpu"})
        for a in arrays
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    t1 = os.times()
    return (t1.user - t0.user) / (time.perf_counter() - w), float(os.cpu_count() or 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--settle", type=int, default=6)
    ap.add_argument("--skip-levers", action="store_true", help="only the settling lever, the profile and the speeds")
    ap.add_argument("--solvers-only", action="store_true", help="only the baseline and newton's other solvers")
    a = ap.parse_args()
    base = BlanketGenConfig().with_overrides(**{"cloth.backend": "newton"})
    NewtonCloth().simulate(knee_job(base, 2, 0))  # warp's kernels compiled and loaded once
    if not a.skip_levers:
        first = run(base, a.frames, a.settle)
        results: dict[str, tuple] = {}
        levers = {"one thread": LEVERS["one thread"]} if a.solvers_only else LEVERS  # the others run one thread
        results.update({name: run(base.with_overrides(**o), a.frames, a.settle) for name, o in levers.items()})
        if not a.solvers_only:
            results["tiled particle solve"] = tiled(base, a.frames, a.settle)
        for name, (kind, p) in OTHER_SOLVERS.items():
            other_solver(base, 1, 0, kind, p)  # its kernels compiled once, outside the timing
            results[name] = other_solver(base, a.frames, a.settle, kind, p)
        last = run(base, a.frames, a.settle)
        b = min(first, last, key=lambda r: r[0])
        print(
            f"{'lever':24s} {'s/frame':>8s} {'ratio':>6s} {'from baseline mean / p99 mm':>28s}"
            f" {'stretch p99 / max':>18s} {'inside body end / most':>23s}"
        )
        for name, (s, v, job) in {"baseline (today)": b, **results}.items():
            d = np.linalg.norm(v - b[1], axis=-1) * 1000
            st = stretch(job, v)
            end, most = inside_share(job, v)
            print(
                f"{name:24s} {s:8.3f} {s / b[0]:6.2f} {d.mean():13.1f} / {np.percentile(d, 99):6.1f}"
                f" {np.percentile(st, 99):10.3f} / {st.max():.3f} {100 * end:12.2f}% / {100 * most:.2f}%"
            )
        if a.solvers_only:
            return 0
    now, before, d = settle_lever(a.frames)
    print(
        f"\nsettling a 2x-steps segment (24 settling frames, {a.frames} moving): {now:.3f} s per simulated frame at"
        f" the base steps, {before:.3f} at the motion's: {before / now:.2f}x; blankets {d:.1f} mm apart on average"
    )
    print("\nwhere the baseline's time goes (warp kernels):")
    for key, secs, n in kernel_profile(base, a.frames, a.settle):
        print(f"  {secs:7.2f} s  {n:5d} launches  {key}")
    ratio, cores = gil_released()
    print(
        f"\ntwo threads launching warp CPU kernels: {ratio:.2f} CPU-seconds per second on {cores:.0f} cores (2 = parallel)"
    )
    speeds = settle_speeds(base, 24)
    print("\nvertex speed over the default 24 settling frames (m/s: median, p99, max), every 8th body sample:")
    for i in range(7, len(speeds), 8):
        print(f"  sample {i + 1:3d}: {speeds[i][0]:.3f} {speeds[i][1]:.3f} {speeds[i][2]:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
