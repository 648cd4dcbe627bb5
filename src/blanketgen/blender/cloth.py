"""Blender's cloth solver as a ClothSimulator (dissertation 4.4)."""

from __future__ import annotations

import logging

import bpy
import numpy as np

from blanketgen.blender import scene as bs
from blanketgen.blender.settings import blender_cloth, collider_friction
from blanketgen.config import ClothConfig
from blanketgen.simulate.base import BlanketInit, ClothJob, FrameCallback

log = logging.getLogger(__name__)


class BlenderCloth:
    """Drapes the blankets over the moving bodies, stepping Blender frame by frame.

    Blender frames 1..S hold the bodies still at the segment's first pose (settling);
    frame S+1+i is video frame i. With ``job.substeps`` = s body samples per video frame,
    Blender runs at fps * s and every s-th frame is a video frame. Body motion is written
    into the collider meshes before each frame is evaluated; jumping frames would freeze
    the cloth, so every frame is stepped.
    """

    extra = "blender"  # the optional dependency group it needs

    def simulate(self, job: ClothJob, on_frame: FrameCallback | None = None) -> np.ndarray:
        cfg = job.settings
        scene = bs.reset()
        sub = job.substeps
        settle = job.settle_frames * sub
        total = settle + len(job.colliders[0].vertices)
        scene.frame_start, scene.frame_end = 1, total
        scene.render.fps = round(job.fps * sub)  # a Blender frame per body sample (60 Hz with 3DPW's poses_60Hz)
        scene.use_gravity = True
        scene.gravity = tuple(float(g) for g in cfg.gravity_m_s2 * job.plan.normal)

        friction = collider_friction(cfg)
        bodies = []
        for k, c in enumerate(job.colliders):
            o = bs.mesh_object("body" if k == 0 else f"body_{k}", c.vertices[0], c.faces)
            bs.collider(o, cfg.collider_thickness_m, friction)
            bodies.append((o, c.vertices))
        bed_v, bed_q = job.plan.bed_box()
        bed = bs.mesh_object("bed", bed_v, bed_q)
        bs.collider(bed, cfg.collider_thickness_m, friction)
        for prop in job.plan.props:  # static furniture (a synthetic scene's pillow)
            bs.collider(bs.mesh_object(prop.name, prop.vertices, prop.triangles), cfg.collider_thickness_m, friction)
        blankets = [
            self._blanket("blanket" if k == 0 else f"blanket_{k}", b, cfg, total) for k, b in enumerate(job.blankets)
        ]
        if len(blankets) > 1:  # blankets rest on one another: each is a collider for the others too
            for o in blankets:
                bs.collider(o, cfg.blender.collision_distance_m, friction)

        out = []
        for f in range(1, total + 1):
            i = max(0, f - settle - 1)
            if f > settle:
                for o, verts in bodies:
                    bs.set_vertices(o, verts[i])
            scene.frame_set(f)
            if f <= settle or (f - settle) % sub:
                continue  # settling, or a sub-frame between two video frames
            i //= sub
            v = np.stack([bs.evaluated_vertices(o) for o in blankets])
            if on_frame is not None:
                if not on_frame(i, v):  # the caller's checks (fall-off, NaN, ...) stop it
                    break
            elif not np.isfinite(v).all():
                log.warning("cloth produced NaN at video frame %d; stopping the segment", i)
                break
            out.append(v)
        shape = (0, len(job.blankets), len(job.blankets[0].rest_vertices), 3)
        return np.stack(out) if out else np.zeros(shape, dtype=np.float32)

    @staticmethod
    def _blanket(name: str, init: BlanketInit, cfg: ClothConfig, total: int) -> bpy.types.Object:
        blanket = bs.mesh_object(name, init.rest_vertices, init.quads)
        mod = blanket.modifiers.new("Cloth", "CLOTH")
        own = blender_cloth(cfg, init.size_m, len(init.rest_vertices))
        s = mod.settings
        s.quality = cfg.blender.quality
        s.mass = own.mass
        s.tension_stiffness = s.compression_stiffness = own.tension
        s.shear_stiffness = own.shear
        s.bending_stiffness = own.bending
        s.air_damping = own.air_damping
        s.effector_weights.gravity = 1.0
        c = mod.collision_settings
        c.collision_quality = cfg.blender.collision_quality
        c.distance_min = cfg.blender.collision_distance_m
        c.use_self_collision = cfg.self_collision
        mod.point_cache.frame_start = 1
        mod.point_cache.frame_end = total
        return blanket
