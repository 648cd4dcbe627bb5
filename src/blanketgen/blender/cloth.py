"""Blender's cloth solver as a ClothSimulator (seed 4.4)."""

from __future__ import annotations

import logging

import numpy as np

import bpy
from blanketgen.blender import scene as bs
from blanketgen.simulate.base import ClothJob, FrameCallback

log = logging.getLogger(__name__)


class BlenderCloth:
    """Drapes the blanket over the moving body, stepping Blender frame by frame.

    Blender frames 1..S hold the body still at the segment's first pose (settling); frame
    S+1+i is video frame i. With ``job.substeps`` = s body samples per video frame, Blender
    runs at 30 s fps and every s-th frame is a video frame. Body motion is written into the collider mesh before each
    frame is evaluated; jumping frames would freeze the cloth, so every frame is stepped.
    """

    def simulate(self, job: ClothJob, on_frame: FrameCallback | None = None) -> np.ndarray:
        cfg = job.cloth
        scene = bs.reset()
        sub = job.substeps
        settle = cfg.settle_frames * sub
        total = settle + len(job.body_vertices)
        scene.frame_start, scene.frame_end = 1, total
        scene.render.fps = 30 * sub  # a Blender frame per body sample (60 Hz with 3DPW's poses_60Hz)
        scene.use_gravity = True
        scene.gravity = tuple(float(g) for g in cfg.gravity_m_s2 * job.plan.normal)

        body = bs.mesh_object("body", job.body_vertices[0], job.body_faces)
        bs.collider(body, cfg.collider_thickness_m, cfg.friction)
        others = []
        for k, (verts, faces) in enumerate(job.extra_colliders or []):
            o = bs.mesh_object(f"body_{k + 1}", verts[0], faces)
            bs.collider(o, cfg.collider_thickness_m, cfg.friction)
            others.append((o, verts))
        bed_v, bed_q = job.plan.bed_box()
        bed = bs.mesh_object("bed", bed_v, bed_q)
        bs.collider(bed, cfg.collider_thickness_m, cfg.friction)

        blanket = bs.mesh_object("blanket", job.plan.blanket_vertices, job.plan.blanket_quads)
        mod = blanket.modifiers.new("Cloth", "CLOTH")
        s = mod.settings
        s.quality = cfg.quality
        s.mass = cfg.mass_kg
        s.tension_stiffness = s.compression_stiffness = cfg.tension_stiffness
        s.shear_stiffness = cfg.shear_stiffness
        s.bending_stiffness = cfg.bending_stiffness
        s.air_damping = cfg.air_damping
        s.effector_weights.gravity = 1.0
        c = mod.collision_settings
        c.collision_quality = cfg.collision_quality
        c.distance_min = cfg.collision_distance_m
        c.use_self_collision = cfg.self_collision
        mod.point_cache.frame_start = 1
        mod.point_cache.frame_end = total

        out = []
        for f in range(1, total + 1):
            i = max(0, f - settle - 1)
            if f > settle:
                bs.set_vertices(body, job.body_vertices[i])
                for o, verts in others:
                    bs.set_vertices(o, verts[i])
            scene.frame_set(f)
            if f <= settle or (f - settle) % sub:
                continue  # settling, or a sub-frame between two video frames
            i //= sub
            v = bs.evaluated_vertices(blanket)
            if on_frame is not None:
                if not on_frame(i, v):  # the caller's checks (fall-off, NaN, ...) stop it
                    break
            elif not np.isfinite(v).all():
                log.warning("cloth produced NaN at video frame %d; stopping the segment", i)
                break
            out.append(v)
        m = len(job.plan.blanket_vertices)
        return np.stack(out) if out else np.zeros((0, m, 3), dtype=np.float32)
