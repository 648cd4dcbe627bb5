"""newton's VBD cloth solver as a ClothSimulator (``cloth.backend: newton``).

The same job as Blender's cloth (simulate.base.ClothJob): every subject's deforming body
is a triangle-mesh collider whose vertices move at every solver step (linearly between
the job's body samples, with their velocities, so friction carries the blanket along),
the bed is a box, the plan's props (a pillow) static meshes, gravity points along the plan's normal, and the blankets start from
their rest grids and settle for ``settle_frames`` frames over the first pose.

The cloth settings (config.ClothConfig) are in VBD's units: the vertex mass is the mass per
area over the blanket's flat size, shared among its vertices; the membrane stiffness (tri_ke =
tri_ka) is ``stretch_stiffness_n_m``; bending (edge_ke) ``bend_stiffness_n``; the Coulomb
friction ``friction``; the particle radius ``collider_thickness_m``, so the blanket rests that
far off skin and bed as Blender's outer collider thickness keeps it. VBD converges per step,
so the solver runs many short steps of one iteration each (``cloth.newton.steps_per_frame``);
a segment whose bodies move further than ``cloth.newton.max_body_step_m`` a step (a walking
foot) takes a whole multiple of those steps (``steps_per_sample``).

warp compiles its kernels once per machine (cached under ~/.cache/warp); on CPU they run
on one thread, and the same input gives the same bytes.
"""

from __future__ import annotations

import logging

import numpy as np

from blanketgen.device import DeviceError
from blanketgen.mesh.grid import quads_to_triangles
from blanketgen.newton import settings as vs
from blanketgen.newton.settings import (
    base_steps,
    batch_conflict,
    feet_margin,
    particle_mass,
    step_multiple,
    steps_per_sample,
)
from blanketgen.scene.placement import ScenePlan
from blanketgen.silence import fd_silenced
from blanketgen.simulate.base import ClothJob, FrameCallback

log = logging.getLogger(__name__)


def _warp(device: str):
    """warp and newton, imported quietly (warp prints a banner and compiles on first use)."""
    with fd_silenced(1), fd_silenced(2):  # the banner, and a CUDA-driver note on machines without one
        import newton
        import warp as wp

        wp.config.log_level = wp.LOG_ERROR
        wp.init()
        if device != "cpu" and not wp.is_cuda_available():
            raise DeviceError(f"--device {device}: warp sees no CUDA GPU here; use --device cpu")
    return wp, newton


class NewtonCloth:
    """Drapes the blankets over the moving bodies with newton's VBD solver (warp kernels,
    CPU or CUDA)."""

    extra = "newton"  # the optional dependency group it needs

    def __init__(self, device: str = "cpu") -> None:
        self.device = device

    def simulate(self, job: ClothJob, on_frame: FrameCallback | None = None) -> np.ndarray:
        return self.simulate_batch([job], [on_frame])[0]

    def simulate_batch(
        self, jobs: list[ClothJob], callbacks: list[FrameCallback | None] | None = None
    ) -> list[np.ndarray]:
        """Several segments as separate worlds of one model, stepped together (what fills a
        GPU). They must share the body sample rate and the VBD settings, and each holds one
        blanket (VBD's blanket-blanket contact does not separate worlds). A segment whose
        callback stops it, or whose motion ends, stays in the model and is no longer read."""
        wp, newton = _warp(self.device)
        calls: list[FrameCallback | None] = list(callbacks) if callbacks is not None else [None] * len(jobs)
        if len(jobs) > 1 and (why := self.batch_conflict(jobs)) is not None:
            raise ValueError(why)
        dev = "cuda:0" if self.device == "cuda" else self.device
        with wp.ScopedDevice(dev):
            return _Worlds(wp, newton, jobs).run(calls)

    @staticmethod
    def batch_conflict(jobs: list[ClothJob]) -> str | None:
        """Why these segments cannot be one model's worlds (None when they can)."""
        return batch_conflict(jobs)


class _Worlds:
    """The segments' model (a world each), solver and state, built once and stepped to the end."""

    def __init__(self, wp, newton, jobs: list[ClothJob]) -> None:
        self.jobs = jobs
        cfg = jobs[0].settings
        b = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
        self.meshes: list[list] = []  # per world, its bodies' meshes
        self.body_shapes: list[list[int]] = []
        self.owners: list[list[int]] = []  # per world, the collider each body mesh follows
        self.ranges: list[list[tuple[int, int]]] = []  # per world, each blanket's particles
        for job in jobs:
            c = job.settings
            g = c.gravity_m_s2 * np.asarray(job.plan.normal, dtype=np.float64)
            b.begin_world(gravity=tuple(float(x) for x in g))
            shape = newton.ModelBuilder.ShapeConfig(
                ke=c.newton.contact_ke, kd=0.0, mu=c.friction, has_shape_collision=False
            )
            hands, feet = (
                newton.ModelBuilder.ShapeConfig(
                    ke=c.newton.contact_ke, kd=0.0, mu=c.friction, has_shape_collision=False, margin=m
                )
                for m in (vs.EXTREMITY_MARGIN_M, feet_margin(job))
            )
            meshes, shapes, owners = [], [], []
            for k, col in enumerate(job.colliders):
                faces = np.asarray(col.faces)
                parts = [(faces, shape)]
                for mask, config in (
                    (col.thin & ~col.feet, hands),
                    (col.feet, feet),
                ):  # the hands and feet again, inflated
                    if mask.any():
                        parts.append((faces[mask], config))
                for tris, config in parts:
                    mesh = newton.Mesh(
                        np.asarray(col.vertices[0], np.float32),
                        tris.astype(np.int32).ravel(),
                        compute_inertia=False,
                        is_solid=True,
                    )
                    shapes.append(b.add_shape_mesh(body=-1, mesh=mesh, cfg=config))
                    meshes.append(mesh)
                    owners.append(k)
            _add_bed(wp, b, job.plan, shape)
            for prop in job.plan.props:  # static: finalize() may share one mesh between worlds
                b.add_shape_mesh(
                    body=-1,
                    mesh=newton.Mesh(
                        np.asarray(prop.vertices, np.float32),
                        np.asarray(prop.triangles, np.int32).ravel(),
                        compute_inertia=False,
                        is_solid=True,
                    ),
                    cfg=shape,
                )
            ranges = []
            for init in job.blankets:
                first = b.particle_count
                ke = c.stretch_stiffness_n_m
                b.add_cloth_mesh(
                    pos=wp.vec3(0.0, 0.0, 0.0),
                    rot=wp.quat_identity(),
                    scale=1.0,
                    vel=wp.vec3(0.0, 0.0, 0.0),
                    vertices=[wp.vec3(*map(float, v)) for v in init.rest_vertices],
                    indices=quads_to_triangles(init.quads).ravel().tolist(),
                    density=1.0,
                    tri_ke=ke,
                    tri_ka=ke,
                    tri_kd=1e-4,
                    edge_ke=c.bend_stiffness_n,
                    edge_kd=1e-3,
                    particle_radius=c.collider_thickness_m,
                )
                ranges.append((first, b.particle_count))
            b.end_world()
            self.meshes.append(meshes)
            self.body_shapes.append(shapes)
            self.owners.append(owners)
            self.ranges.append(ranges)
        b.color(include_bending=True)
        model = b.finalize()
        mass = np.zeros(model.particle_count, np.float32)
        for job, ranges in zip(jobs, self.ranges, strict=True):
            for init, (lo, hi) in zip(job.blankets, ranges, strict=True):
                mass[lo:hi] = particle_mass(job, init)
        model.particle_mass.assign(mass)
        model.particle_inv_mass.assign(1.0 / mass)
        model.soft_contact_ke, model.soft_contact_kd, model.soft_contact_mu = cfg.newton.contact_ke, 0.0, cfg.friction
        self._widen_body_boxes(model)
        self._own_body_meshes(wp, model)
        pipeline = newton.CollisionPipeline(model, broad_phase="nxn", soft_contact_gap=cfg.collider_thickness_m)
        self_contact = len(jobs) == 1 and len(jobs[0].blankets) > 1  # blankets rest on one another
        self.solver = newton.solvers.SolverVBD(
            model,
            iterations=cfg.newton.iterations,
            collision_pipeline=pipeline,
            particle_enable_tile_solve=False,
            particle_enable_self_contact=self_contact,
            particle_self_contact_margin=cfg.collider_thickness_m,
            particle_self_contact_gap=cfg.collider_thickness_m,
        )
        self.state, self.next = model.state(), model.state()
        self.control = model.control()

    def _widen_body_boxes(self, model) -> None:
        """newton fixes each shape's broad-phase box at finalize() from the first pose: the
        bodies move, so their boxes cover the whole segment."""
        lo, hi = model.shape_collision_aabb_lower.numpy(), model.shape_collision_aabb_upper.numpy()
        for job, shapes, owners in zip(self.jobs, self.body_shapes, self.owners, strict=True):
            for k, owner in zip(shapes, owners, strict=True):
                v = np.asarray(job.colliders[owner].vertices).reshape(-1, 3)
                lo[k], hi[k] = v.min(0) - vs.AABB_MARGIN_M, v.max(0) + vs.AABB_MARGIN_M
        model.shape_collision_aabb_lower.assign(lo)
        model.shape_collision_aabb_upper.assign(hi)

    def _own_body_meshes(self, wp, model) -> None:
        """A warp mesh of its own for every body shape: finalize() shares one between shapes
        of equal content (the same subject in two batched worlds), and each must move alone."""
        ptr = model.shape_source_ptr.numpy()
        self.warp_meshes: list[list] = []
        for meshes, shapes in zip(self.meshes, self.body_shapes, strict=True):
            own = []
            for mesh, k in zip(meshes, shapes, strict=True):
                points = wp.array(np.asarray(mesh.vertices, np.float32), dtype=wp.vec3)
                m = wp.Mesh(
                    points=points,
                    velocities=wp.zeros_like(points),
                    indices=wp.array(np.asarray(mesh.indices, np.int32).ravel(), dtype=wp.int32),
                )
                ptr[k] = m.id
                own.append(m)
            self.warp_meshes.append(own)
        model.shape_source_ptr.assign(ptr)

    def run(self, callbacks: list[FrameCallback | None]) -> list[np.ndarray]:
        first = self.jobs[0]
        sub = first.substeps
        steps = steps_per_sample(first)  # the batch's, checked equal by batch_conflict
        base = base_steps(first)
        if steps > base:
            log.info(
                "bodies move up to %.0f mm a sample: %d solver steps a sample, not %d (cloth.newton.max_body_step_m)",
                1000 * first.furthest_move_m,
                steps,
                base,
            )
        if step_multiple(first) > vs.MAX_STEP_MULTIPLE:
            log.warning(
                "bodies move up to %.0f mm a sample: %.1f mm a step even at %dx the solver steps; the blanket "
                "may stretch (quality control cuts it then)",
                1000 * first.furthest_move_m,
                1000 * first.furthest_move_m / steps,
                vs.MAX_STEP_MULTIPLE,
            )
        rate = first.fps * sub  # body samples per second
        dt = 1.0 / (rate * steps)
        settle = [j.settle_frames * sub for j in self.jobs]
        samples = [len(j.colliders[0].vertices) for j in self.jobs]
        out: list[list[np.ndarray]] = [[] for _ in self.jobs]
        live = [True] * len(self.jobs)
        for f in range(max(s + n for s, n in zip(settle, samples, strict=True))):
            frame = [(max(0, min(f - s, n - 1)), f > s and f - s < n) for s, n in zip(settle, samples, strict=True)]
            for s in range(steps):
                for w, (i, moving) in enumerate(frame):
                    prev = i - 1 if moving else i
                    self._move_bodies(w, prev, i, (s + 1) / steps, rate if moving else 0.0)
                self.state.clear_forces()
                self.solver.step(self.state, self.next, self.control, None, dt)
                self.state, self.next = self.next, self.state
            q = None
            for w in range(len(self.jobs)):
                i = f - settle[w]
                if not live[w] or i < 0 or i >= samples[w] or (i + 1) % sub:
                    continue  # stopped, settling, ended, or a sample between two video frames
                q = self.state.particle_q.numpy() if q is None else q
                v = np.stack([q[a:b] for a, b in self.ranges[w]])
                live[w] = self._keep(callbacks[w], i // sub, v)
                if live[w]:
                    out[w].append(v)
            if not any(live):
                break
        return [
            np.stack(o) if o else np.zeros((0, len(j.blankets), len(j.blankets[0].rest_vertices), 3), np.float32)
            for o, j in zip(out, self.jobs, strict=True)
        ]

    @staticmethod
    def _keep(on_frame: FrameCallback | None, k: int, v: np.ndarray) -> bool:
        if on_frame is not None:
            return on_frame(k, v)
        if not np.isfinite(v).all():
            log.warning("cloth produced NaN at video frame %d; stopping the segment", k)
            return False
        return True

    def _move_bodies(self, w: int, i0: int, i1: int, a: float, rate: float) -> None:
        for mesh, owner in zip(self.warp_meshes[w], self.owners[w], strict=True):
            c = self.jobs[w].colliders[owner]
            v0, v1 = c.vertices[i0], c.vertices[i1]
            mesh.points.assign((v0 + a * (v1 - v0)).astype(np.float32))
            mesh.velocities.assign(((v1 - v0) * rate).astype(np.float32))
            mesh.refit()


def _add_bed(wp, builder, plan: ScenePlan, shape) -> None:
    """The bed cuboid of plan.bed_box() as a static box: its top face at plan.bed.origin."""
    L, W = plan.bed_size
    T = plan.bed_thickness
    axes = np.array(plan.bed.axes, dtype=np.float64)
    if np.linalg.det(axes) < 0:  # a box is symmetric: a right-handed frame with the same faces
        axes[2] = -axes[2]
    centre = np.asarray(plan.bed.origin) + np.asarray(plan.bed.axes)[2] * T / 2
    rot = wp.quat_from_matrix(wp.mat33(*axes.T.ravel().tolist()))
    builder.add_shape_box(
        body=-1, xform=wp.transform(wp.vec3(*map(float, centre)), rot), hx=L / 2, hy=W / 2, hz=T / 2, cfg=shape
    )
