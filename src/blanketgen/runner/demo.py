"""The embedded default: a self-made 3DPW sequence, augmented, with a before/after preview.

No licensed data is needed. The sequence is the "knee bend" of dissertation 5.3.2:
a body lying on its back on a bed, the right knee bent with the foot beside the left knee,
then the legs swap. Poses are written in SMPL's convention (72 axis-angle values, world
frame Y up) with camera track, intrinsics, joint positions and 2D joints, exactly as a
3DPW sequence file; the "original video" is that body rendered on a visible bed.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.body.base import BodyModel
from blanketgen.body.factory import make_body_model
from blanketgen.body.joints import OPENPOSE18_FROM_SMPL
from blanketgen.body.skeleton import SMPL_NEUTRAL_J0, forward_kinematics
from blanketgen.camera import Intrinsics, project, world_to_camera
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import IMAGE_NAME, write_sequence
from blanketgen.render.base import Renderer, RenderFrame, RenderJob
from blanketgen.render.registry import make_renderer
from blanketgen.scene.placement import Frame3, ScenePlan

log = logging.getLogger(__name__)

DEMO_SEQUENCE = "knee_bend"
DEMO_SPLIT = "test"


def knee_bend_poses(
    n_frames: int, amplitude: float = np.deg2rad(55.0), timing_s: float = 1.0, fps: float = 30.0
) -> np.ndarray:
    """(n, 72) SMPL poses: lying on the back, the bent knee swapping sides every ``timing_s``.

    The speed is the protocol's (one position change per timing, 0.5-2 s in BlanketSet),
    whatever the number of frames: a short demo shows part of a swap, a long one several.
    Hip flexion is a negative rotation about SMPL's X axis, knee flexion a positive one;
    with thigh and shin of about equal length, a knee angle twice the hip angle keeps the
    foot on the bed.
    """
    phase = np.pi * np.arange(n_frames) / (fps * timing_s)
    right = amplitude * 0.5 * (1 + np.cos(phase))
    left = amplitude * 0.5 * (1 - np.cos(phase))
    p = np.zeros((n_frames, 24, 3))
    p[:, 0, 0] = -np.pi / 2  # face up: SMPL's front (+Z) turned to world +Y
    p[:, 16, 2], p[:, 17, 2] = -1.25, 1.25  # arms down along the sides
    p[:, 18, 1], p[:, 19, 1] = -0.15, 0.15
    for hip, knee, ankle, a in ((1, 4, 7, left), (2, 5, 8, right)):
        p[:, hip, 0] = -a
        p[:, knee, 0] = 2 * a
        p[:, ankle, 0] = -0.6 * a
    return p.reshape(n_frames, 72)


def look_at(center: np.ndarray, target: np.ndarray, down: np.ndarray) -> np.ndarray:
    """World -> OpenCV camera extrinsic looking from ``center`` at ``target``, image-down ~ ``down``."""
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(down, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    E = np.eye(4)
    E[:3, :3] = np.stack([x, y, z])
    E[:3, 3] = -E[:3, :3] @ center
    return E


def detections(uv: np.ndarray, image_side: int, rng: np.random.Generator, miss: float = 0.05) -> np.ndarray:
    """(n, 24, 2) projected SMPL joints -> (n, 3, 18) poses2d as 3DPW stores OpenPose's:
    COCO-18 order, 5 px of scatter at a 1920 px image side, some joints missed (zeros)."""
    n = len(uv)
    out = np.zeros((n, 3, 18))
    for k, s in enumerate(OPENPOSE18_FROM_SMPL):
        if s >= 0:
            out[:, :2, k] = uv[:, s] + rng.normal(0.0, 5.0 * image_side / 1920, (n, 2))
            out[:, 2, k] = rng.uniform(0.5, 0.95, n)
    out[np.repeat((rng.uniform(size=(n, 1, 18)) < miss), 3, axis=1)] = 0.0
    return out


@dataclass
class DemoSource:
    root: Path
    pickle: Path
    frames: int
    seconds: float


def make_demo_source(
    root: Path,
    frames: int,
    size: tuple[int, int],
    cfg: BlanketGenConfig,
    body: BodyModel | None = None,
    renderer: Renderer | None = None,
) -> DemoSource:
    """Write the knee-bend sequence as a 3DPW root under ``root`` (pickle + frames rendered
    by ``cfg.render.backend`` with the run's render settings)."""
    t0 = time.perf_counter()
    body = body or make_body_model("anny")
    W, H = size
    # Motion sampled at 60 Hz like 3DPW's IMU poses; images are the even samples.
    poses_60 = knee_bend_poses(2 * frames, fps=60.0)
    poses = poses_60[::2]
    frame_ids = 2 * np.arange(frames)
    # The joints are what real 3DPW has: SMPL's kinematics of the poses on SMPL's neutral
    # skeleton, not the body model's own joints (which would make any fit error zero).
    # Place the pelvis so the body's back rests on the mattress (y = 0) in the first frame.
    first = body.pose(
        poses[:1], np.zeros(10), np.zeros((1, 3)), joints_world=forward_kinematics(poses[:1], -SMPL_NEUTRAL_J0[None])
    )
    lift = 0.005 - float(first.vertices[0, :, 1].min())
    trans = np.tile([0.0, lift, 0.0], (frames, 1)) - SMPL_NEUTRAL_J0
    joints = forward_kinematics(poses, trans)
    if body.name == "smpl":  # the user's SMPL file defines the skeleton
        joints = body.pose(poses, np.zeros(10), trans).joints
    posed = body.pose(poses, np.zeros(10), trans, joints_world=joints)

    # A fixed camera straight above the bed (its optical axis sets gravity, dissertation 4.3), image-up toward the head.
    f = 1.05 * H
    K = Intrinsics(f, f, (W - 1) / 2.0, (H - 1) / 2.0, W, H)
    E = look_at(np.array([0.0, 2.3, 0.1]), np.array([0.0, 0.1, 0.05]), np.array([0.0, 0.0, 1.0]))
    cams = np.tile(E, (frames, 1, 1))

    j_cam = world_to_camera(joints, E)
    poses2d = detections(project(j_cam, K), max(W, H), np.random.default_rng(0))
    seq = {
        "sequence": DEMO_SEQUENCE,
        "betas": [np.zeros(10)],
        "poses": [poses],
        "trans": [trans],
        "poses_60Hz": [poses_60],
        "trans_60Hz": [np.repeat(trans, 2, axis=0)],
        "betas_clothed": [np.zeros(10)],
        "v_template_clothed": [None],
        "genders": ["n"],
        "texture_maps": [None],
        "poses2d": [poses2d],
        "jointPositions": [joints.reshape(frames, 72)],
        "img_frame_ids": frame_ids,
        "cam_poses": cams,
        "campose_valid": [np.ones(frames, dtype=bool)],
        "cam_intrinsics": K.matrix,
    }
    pkl = write_sequence(root, DEMO_SPLIT, seq)

    # The "original video": the same body, skin-coloured, on a visible bed.
    n = np.array([0.0, -1.0, 0.0])
    u = np.array([0.0, 0.0, -1.0])
    mid_z = float(joints[0, [15, 7, 8], 2].mean())
    bed = Frame3(np.array([0.0, 0.0, mid_z]), np.stack([u, np.cross(n, u), n]))
    plan = ScenePlan(n, bed, (2.1, 1.0), 0.5, np.zeros((0, 3)), np.zeros((0, 4), dtype=int))
    job = RenderJob(K, [posed.faces], plan, (), cfg.render, "source")
    if renderer is None:
        renderer = make_renderer(cfg.render.backend, cfg.device)
    img_dir = Path(root) / "imageFiles" / DEMO_SEQUENCE
    img_dir.mkdir(parents=True, exist_ok=True)
    for i, rgba in enumerate(renderer.render(job, (RenderFrame(E, [posed.vertices[i]]) for i in range(frames)))):
        Image.fromarray((np.clip(rgba[..., :3], 0, 1) * 255).round().astype(np.uint8)).save(
            img_dir / IMAGE_NAME.format(i), quality=95
        )
    return DemoSource(Path(root), pkl, frames, time.perf_counter() - t0)
