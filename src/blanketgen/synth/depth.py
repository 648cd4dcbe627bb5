"""Depth and IR-like frames from the Kinect's depth camera, for every blanketed frame.

Per frame, the bodies, the blanket (the simulated control mesh, as quality control checked
it) and the bed are z-buffered (mesh.raster, pixel centres as camera.project) from the
depth camera (synth.kinect: NFOV 2x2 binned, 320 x 288, tilted 6 degrees, 32 mm beside the
colour camera). Written as the Azure Kinect writes them:

- ``depth_XXXXX.png``: 16-bit, millimetres of camera z, 0 where nothing is within the
  depth range (0.5-5.46 m), the blanket's surface where the blanket is;
- ``ir_XXXXX.png``: 16-bit active-IR-like intensity, the emitter at the camera: albedo x
  cos(incidence) / distance^2 (normalised so a 1 m-away sheet facing the camera reads
  ``IR_AT_1M``), an approximation of the Kinect's IR image, not its sensor model.

Paths: ``OUT/depth/<split>/<sequence>/<video>/`` beside ``imageFiles``, frame numbers the
recording's own. The runner simulates in a frame pinned at the subject's pelvis
(scene.placement); the depth camera is the colour one's pinned extrinsic times their
fixed relative pose, so no world coordinates are needed here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.body.base import BodyModel
from blanketgen.camera import world_to_camera
from blanketgen.config import BlanketGenConfig
from blanketgen.mesh.grid import quads_to_triangles
from blanketgen.mesh.raster import owner_map, rasterize_depth
from blanketgen.runner.replay import written_segments
from blanketgen.synth import kinect

IR_AT_1M = 20000
ALBEDO = {"body": 0.55, "blanket": 0.45, "bed": 0.8}  # near-infrared reflectance, rough


def _ir(depth_m: np.ndarray, albedo: np.ndarray, K) -> np.ndarray:
    """Intensity from the depth map: normals from its back-projected neighbours."""
    h, w = depth_m.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    z = np.where(np.isfinite(depth_m), depth_m, np.nan)
    P = np.stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z], axis=-1)
    n = np.cross(np.gradient(P, axis=1), np.gradient(P, axis=0))
    n /= np.linalg.norm(n, axis=-1, keepdims=True) + 1e-12
    ray = P / (np.linalg.norm(P, axis=-1, keepdims=True) + 1e-12)
    cos = np.abs((n * ray).sum(-1))
    dist = np.linalg.norm(P, axis=-1)
    ir = IR_AT_1M / ALBEDO["bed"] * albedo * cos / np.maximum(dist, 0.1) ** 2
    return np.nan_to_num(np.clip(ir, 0, 65535), nan=0.0).astype(np.uint16)


def write_depth(out: Path, cfg: BlanketGenConfig, body: BodyModel) -> list[Path]:
    """Depth and IR frames for every written frame of ``out/augmented``; returns the folders."""
    out = Path(out)
    aug, src = out / "augmented", out / "source"
    m = kinect.mount(np.zeros(3))
    relative = m.depth @ np.linalg.inv(m.color)  # colour camera -> depth camera
    Kd = kinect.depth_intrinsics()
    lo, hi = kinect.DEPTH_RANGE_M
    folders = []
    for written in written_segments(cfg, body, src, aug):
        s, sc, blanket = written.segment, written.scene, written.blanket
        bed_v, bed_q = sc.plan.bed_box()
        tris = quads_to_triangles(sc.plan.blanket_quads)
        folder = aug / "depth" / s.split / s.sequence / s.video
        folder.mkdir(parents=True, exist_ok=True)
        for i in range(s.frames):
            E = relative @ sc.E[i]
            meshes = [(v[i], f, "body") for _, v, f in sc.bodies] + [
                (blanket[i], tris, "blanket"),
                (bed_v, quads_to_triangles(bed_q), "bed"),
            ]
            meshes += [
                (prop.vertices, prop.triangles, "bed") for prop in sc.plan.props
            ]  # the pillow: cloth like the sheet
            depths = [rasterize_depth(world_to_camera(np.asarray(v, np.float64), E), f, Kd) for v, f, _ in meshes]
            owner, nearest = owner_map(depths)
            albedo = np.array([ALBEDO[kind] for _, _, kind in meshes])[np.maximum(owner, 0)]
            valid = np.isfinite(nearest) & (nearest >= lo) & (nearest <= hi)
            mm = np.where(valid, np.round(nearest * 1000.0), 0).astype(np.uint16)
            ir = np.where(valid, _ir(np.where(valid, nearest, np.inf), albedo, Kd), 0).astype(np.uint16)
            frame = s.start + i
            Image.fromarray(mm).save(folder / f"depth_{frame:05d}.png")
            Image.fromarray(ir).save(folder / f"ir_{frame:05d}.png")
        folders.append(folder)
    return folders
