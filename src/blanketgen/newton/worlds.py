"""newton's model of a batch of cloth jobs: one world per segment, with its bodies as moving
triangle-mesh colliders, the bed as a box, the props as static meshes and the blankets as VBD
cloth, plus the solver and its two states. newton.cloth steps it."""

from __future__ import annotations

import numpy as np

from blanketgen.mesh.grid import quads_to_triangles
from blanketgen.newton import settings as vs
from blanketgen.newton.settings import feet_margin, particle_mass
from blanketgen.scene.placement import ScenePlan
from blanketgen.simulate.base import ClothJob


class Worlds:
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

    def move_bodies(self, w: int, i0: int, i1: int, a: float, rate: float) -> None:
        """World w's body meshes at fraction a of the way from sample i0 to i1, moving at rate
        samples a second (0 while the blanket settles)."""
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
