"""newton's VBD cloth solver as a ClothSimulator (``cloth.backend: newton``).

The same job as Blender's cloth (simulate.base.ClothJob): every subject's deforming body
is a triangle-mesh collider whose vertices move at every solver step (linearly between
the job's body samples, with their velocities, so friction carries the blanket along),
the bed is a box, gravity points along the plan's normal, and the blankets start from
their rest grids and settle for ``settle_frames`` frames over the first pose.

Blender's settings map onto VBD's as follows (the constants below, chosen on the demo's
knee bend against Blender in one run; benchmarks/backends.py measures the result):
vertex mass is ``mass_kg`` exactly; membrane stiffness (tri_ke = tri_ka) is
``tension_stiffness`` x TENSION_KE; bending (edge_ke) ``bending_stiffness`` x BENDING_KE;
Coulomb friction ``friction`` x FRICTION_MU; the particle radius is
``collider_thickness_m``, so the blanket rests that far off skin and bed as Blender's
outer collider thickness keeps it. VBD converges per step, so the solver runs many short
steps of one iteration each (``vbd_steps_per_frame``): on the knee bend 20 steps x 1
iteration stretched the grid less (p99 1.10-1.27) than 5 x 5 (1.18-1.37) for less time.

warp compiles its kernels once per machine (cached under ~/.cache/warp); on CPU they run
on one thread, and the same input gives the same bytes.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from blanketgen.config import ClothConfig
from blanketgen.scene.placement import ScenePlan, quads_to_triangles
from blanketgen.silence import fd_silenced
from blanketgen.simulate.base import ClothJob, FrameCallback

log = logging.getLogger(__name__)

TENSION_KE = 1e4 / 15.0  # Blender's default tension 15 -> VBD membrane stiffness 1e4 (N/m)
BENDING_KE = 2.0  # Blender's bending 0.5 -> edge_ke 1
FRICTION_MU = 0.4  # Blender's cloth_friction 5 -> mu 2: with mu 0.5 the blanket slid off the raised knee
AABB_MARGIN_M = 0.1  # a moving body's broad-phase box: its extent over the whole segment, widened by this


def _warp(device: str):
    """warp and newton, imported quietly (warp prints a banner and compiles on first use)."""
    with fd_silenced(1), fd_silenced(2):  # the banner, and a CUDA-driver note on machines without one
        import newton
        import warp as wp

        wp.config.log_level = wp.LOG_ERROR
        wp.init()
        if device != "cpu" and not wp.is_cuda_available():
            raise RuntimeError(f"--device {device}: warp sees no CUDA GPU here; use --device cpu")
    return wp, newton


class NewtonCloth:
    """Drapes the blankets over the moving bodies with newton's VBD solver (warp kernels,
    CPU or CUDA)."""

    def __init__(self, device: str = "cpu") -> None:
        self.device = device

    def simulate(self, job: ClothJob, on_frame: FrameCallback | None = None) -> np.ndarray:
        wp, newton = _warp(self.device)
        cfg = job.settings
        dev = "cuda:0" if self.device == "cuda" else self.device
        with wp.ScopedDevice(dev):
            world = _World(wp, newton, job, cfg)
            return world.run(job, on_frame)


class _World:
    """One segment's model, solver and state, built once and stepped to the end."""

    def __init__(self, wp, newton, job: ClothJob, cfg: ClothConfig) -> None:
        self.wp = wp
        g = cfg.gravity_m_s2 * np.asarray(job.plan.normal, dtype=np.float64)
        b = newton.ModelBuilder(gravity=tuple(float(x) for x in g))
        mu = cfg.friction * FRICTION_MU
        shape = newton.ModelBuilder.ShapeConfig(ke=cfg.vbd_contact_ke, kd=0.0, mu=mu, has_shape_collision=False)
        self.meshes = []
        for c in job.colliders:
            mesh = newton.Mesh(np.asarray(c.vertices[0], np.float32), np.asarray(c.faces, np.int32).ravel(),
                               compute_inertia=False, is_solid=True)
            b.add_shape_mesh(body=-1, mesh=mesh, cfg=shape)
            self.meshes.append(mesh)
        _add_bed(wp, b, job.plan, shape)
        self.ranges = []
        for init in job.blankets:
            first = b.particle_count
            b.add_cloth_mesh(pos=wp.vec3(0.0, 0.0, 0.0), rot=wp.quat_identity(), scale=1.0, vel=wp.vec3(0.0, 0.0, 0.0),
                             vertices=[wp.vec3(*map(float, v)) for v in init.rest_vertices],
                             indices=quads_to_triangles(init.quads).ravel().tolist(), density=1.0,
                             tri_ke=cfg.tension_stiffness * TENSION_KE, tri_ka=cfg.tension_stiffness * TENSION_KE, tri_kd=1e-4,
                             edge_ke=cfg.bending_stiffness * BENDING_KE, edge_kd=1e-3, particle_radius=cfg.collider_thickness_m)
            self.ranges.append((first, b.particle_count))
        b.color(include_bending=True)
        model = b.finalize()
        n = model.particle_count
        model.particle_mass.assign(np.full(n, cfg.mass_kg, np.float32))  # Blender's vertex mass, whatever the grid's area
        model.particle_inv_mass.assign(np.full(n, 1.0 / cfg.mass_kg, np.float32))
        model.soft_contact_ke, model.soft_contact_kd, model.soft_contact_mu = cfg.vbd_contact_ke, 0.0, mu
        self._widen_body_boxes(model, job)
        pipeline = newton.CollisionPipeline(model, broad_phase="nxn", soft_contact_gap=cfg.collider_thickness_m)
        self_contact = len(job.blankets) > 1  # blankets rest on one another
        self.solver = newton.solvers.SolverVBD(model, iterations=cfg.vbd_iterations, collision_pipeline=pipeline,
                                               particle_enable_tile_solve=False, particle_enable_self_contact=self_contact,
                                               particle_self_contact_margin=cfg.collider_thickness_m,
                                               particle_self_contact_gap=cfg.collider_thickness_m)
        self.model = model
        self.state, self.next = model.state(), model.state()
        self.control = model.control()

    @staticmethod
    def _widen_body_boxes(model, job: ClothJob) -> None:
        """newton fixes each shape's broad-phase box at finalize() from the first pose: the
        bodies move, so their boxes cover the whole segment."""
        lo, hi = model.shape_collision_aabb_lower.numpy(), model.shape_collision_aabb_upper.numpy()
        for k, c in enumerate(job.colliders):
            v = np.asarray(c.vertices).reshape(-1, 3)
            lo[k], hi[k] = v.min(0) - AABB_MARGIN_M, v.max(0) + AABB_MARGIN_M
        model.shape_collision_aabb_lower.assign(lo)
        model.shape_collision_aabb_upper.assign(hi)

    def _move_bodies(self, job: ClothJob, i0: int, i1: int, a: float, rate: float) -> None:
        for mesh, c in zip(self.meshes, job.colliders, strict=True):
            v0, v1 = c.vertices[i0], c.vertices[i1]
            mesh.mesh.points.assign((v0 + a * (v1 - v0)).astype(np.float32))
            mesh.mesh.velocities.assign(((v1 - v0) * rate).astype(np.float32))
            mesh.mesh.refit()

    def run(self, job: ClothJob, on_frame: FrameCallback | None) -> np.ndarray:
        cfg = job.settings
        sub = job.substeps
        steps = max(1, math.ceil(cfg.vbd_steps_per_frame / sub))  # solver steps per body sample
        rate = job.fps * sub  # body samples per second
        dt = 1.0 / (rate * steps)
        settle = job.settle_frames * sub
        samples = len(job.colliders[0].vertices)
        out = []
        for f in range(settle + samples):
            i = max(0, f - settle)
            prev = max(0, i - 1) if f >= settle else 0
            for s in range(steps):
                self._move_bodies(job, prev, i, (s + 1) / steps, rate if f > settle else 0.0)
                self.state.clear_forces()
                self.solver.step(self.state, self.next, self.control, None, dt)
                self.state, self.next = self.next, self.state
            if f < settle or (i + 1) % sub:
                continue  # settling, or a sample between two video frames
            q = self.state.particle_q.numpy()
            v = np.stack([q[a:b] for a, b in self.ranges])
            k = i // sub
            if on_frame is not None:
                if not on_frame(k, v):
                    break
            elif not np.isfinite(v).all():
                log.warning("cloth produced NaN at video frame %d; stopping the segment", k)
                break
            out.append(v)
        shape = (0, len(job.blankets), len(job.blankets[0].rest_vertices), 3)
        return np.stack(out) if out else np.zeros(shape, dtype=np.float32)


def _add_bed(wp, builder, plan: ScenePlan, shape) -> None:
    """The bed cuboid of plan.bed_box() as a static box: its top face at plan.bed.origin."""
    L, W = plan.bed_size
    T = plan.bed_thickness
    axes = np.array(plan.bed.axes, dtype=np.float64)
    if np.linalg.det(axes) < 0:  # a box is symmetric: a right-handed frame with the same faces
        axes[2] = -axes[2]
    centre = np.asarray(plan.bed.origin) + np.asarray(plan.bed.axes)[2] * T / 2
    rot = wp.quat_from_matrix(wp.mat33(*axes.T.ravel().tolist()))
    builder.add_shape_box(body=-1, xform=wp.transform(wp.vec3(*map(float, centre)), rot), hx=L / 2, hy=W / 2, hz=T / 2, cfg=shape)
