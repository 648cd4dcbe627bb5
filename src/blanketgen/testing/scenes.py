"""Synthetic 3DPW-format sequence roots, written independently of blanketgen's own readers
and body code: SMPL's kinematics on a T-pose skeleton, a walking camera, OpenPose-like
detections, gray frames, in Python 2 pickles as 3DPW's files are."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

from blanketgen.body.joints import OPENPOSE18_FROM_SMPL, SMPL_PARENTS
from blanketgen.testing.py2pickle import dumps_py2

# A T-pose skeleton in SMPL's rest frame (Y up, facing +Z), metres.
TPOSE = np.array(
    [
        [0.0, -0.24, 0.03],
        [0.07, -0.33, 0.02],
        [-0.07, -0.33, 0.02],
        [0.0, -0.13, 0.0],
        [0.11, -0.71, 0.02],
        [-0.11, -0.71, 0.02],
        [0.0, 0.0, 0.03],
        [0.07, -1.11, -0.02],
        [-0.07, -1.11, -0.02],
        [0.0, 0.05, 0.03],
        [0.12, -1.17, 0.1],
        [-0.12, -1.17, 0.1],
        [0.0, 0.27, 0.0],
        [0.08, 0.18, 0.0],
        [-0.08, 0.18, 0.0],
        [0.0, 0.34, 0.05],
        [0.18, 0.21, -0.01],
        [-0.18, 0.21, -0.01],
        [0.44, 0.19, -0.03],
        [-0.44, 0.19, -0.03],
        [0.7, 0.2, -0.01],
        [-0.7, 0.2, -0.01],
        [0.78, 0.19, -0.01],
        [-0.78, 0.19, -0.01],
    ]
)

# OpenPose's scatter around the SMPL joints in the fixtures, in pixels of a 1920 px image.
DETECTION_NOISE_PX_AT_1920 = 8.0


def smpl_fk(poses: np.ndarray, trans: np.ndarray, rest: np.ndarray = TPOSE) -> np.ndarray:
    """(N, 72) axis-angle poses, (N, 3) trans -> (N, 24, 3) joints: SMPL's forward kinematics
    on the rest skeleton ``rest`` (the root rotates about its own rest position, then
    ``trans`` is added), written here independently of blanketgen's body code."""
    n = len(poses)
    R = Rotation.from_rotvec(np.asarray(poses, dtype=np.float64).reshape(-1, 3)).as_matrix().reshape(n, 24, 3, 3)
    G = np.zeros((n, 24, 3, 3))
    out = np.zeros((n, 24, 3))
    for j in range(24):
        p = SMPL_PARENTS[j]
        if p < 0:
            G[:, j], out[:, j] = R[:, j], rest[j]
        else:
            G[:, j] = G[:, p] @ R[:, j]
            out[:, j] = out[:, p] + np.einsum("nij,j->ni", G[:, p], rest[j] - rest[p])
    return out + np.asarray(trans)[:, None]


def realistic_poses2d(uv: np.ndarray, rng: np.random.Generator, noise_px: float, miss: float = 0.1) -> np.ndarray:
    """(N, 24, 2) projected SMPL joints -> (N, 3, 18) as 3DPW stores OpenPose detections:
    COCO-18 order (x, y, confidence), a few pixels of noise, some joints missed (all zero)
    and some detected with low confidence."""
    n = len(uv)
    op = np.zeros((n, 3, 18))
    for k, j in enumerate(OPENPOSE18_FROM_SMPL):
        if j >= 0:
            op[:, :2, k] = uv[:, j] + rng.normal(0, noise_px, (n, 2))
            op[:, 2, k] = rng.uniform(0.4, 0.95, n)
    missed = rng.uniform(size=(n, 18)) < miss
    op[:, :, :][np.repeat(missed[:, None], 3, axis=1)] = 0.0
    low = (rng.uniform(size=(n, 18)) < miss) & ~missed
    op[:, 2][low] = 0.05
    return op


def opencv_project(points_world: np.ndarray, K: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Independent of blanketgen.camera: homogeneous K [R|t] X."""
    X = np.concatenate([points_world, np.ones(points_world.shape[:-1] + (1,))], axis=-1)
    x = X @ (K @ E[:3]).T
    return x[..., :2] / x[..., 2:3]


def write_fixture(
    root: Path,
    n_frames: int = 6,
    size=(64, 96),
    subjects: int = 1,
    valid=None,
    name: str = "fixture_seq",
    split: str = "train",
    limb_flick: float = 0.0,
    spacing: float = 1.8,
    focal: float = 80.0,
    swing: float = 0.0,
    knee: float | None = None,
    pan_deg: float = 5.0,
    walk_m: float = 0.1,
    cam_x0: float = 0.0,
) -> Path:
    """A 3DPW-format sequence: walking-camera extrinsics, joints in front of it, gray frames.

    With ``limb_flick`` (radians) it also has 60 Hz poses in which the left knee flicks by
    that angle on every in-between sample, a motion the 30 Hz poses do not show at all.
    ``focal`` is in pixels (80 frames the people small in the tests' 64 x 96 images).
    With ``swing`` (radians) the subjects stand in a T-pose and walk on the spot: the hips
    swing by that much in antiphase at 1 Hz, the knees bend on the forward swing (to ``knee``
    radians at its peak; None: 1.5 x ``swing``), the elbows flex and extend (the standing scene). The camera turns
    by ``pan_deg`` and steps sideways by ``walk_m`` per frame from ``cam_x0`` (the x of its
    world-to-camera translation).
    """
    if knee is not None and not swing:
        raise ValueError("knee sets the walking knees' bend: give swing too")
    rng = np.random.default_rng(0)
    W, H = size
    K = np.array([[focal, 0, W / 2 - 0.3], [0, focal, H / 2 + 0.7], [0, 0, 1]])
    extrinsics = []
    for i in range(n_frames):
        R = Rotation.from_euler("y", pan_deg * i, degrees=True).as_matrix() @ np.diag([1, -1, -1])
        E = np.eye(4)
        E[:3, :3] = R
        E[:3, 3] = [cam_x0 + walk_m * i, 0.9, 3.0]
        extrinsics.append(E)
    cams = np.stack(extrinsics)
    poses, trans, joints, p2d = [], [], [], []
    for s in range(subjects):
        t = np.stack([[spacing * s + 0.02 * i, 0.24, 0.01 * i] for i in range(n_frames)])  # side by side
        # A still pose (small random joint angles, upright) with a slow left knee and elbow.
        pose = np.tile(rng.normal(0, 0.05, 72), (n_frames, 1))
        pose[:, :3] = 0.0
        pose[:, 4 * 3] += 0.02 * np.arange(n_frames)
        pose[:, 18 * 3 + 1] -= 0.02 * np.arange(n_frames)
        if swing:
            phase = 2 * np.pi * np.arange(n_frames) / 30.0 + np.pi * s
            pose[:, 16 * 3 : 18 * 3] = 0.0  # T-pose arms
            pose[:, 1 * 3], pose[:, 2 * 3] = -swing * np.sin(phase), swing * np.sin(phase)  # hips, antiphase
            gain = 1.5 if knee is None else knee / swing  # the knees' peak over the hips'
            pose[:, 4 * 3] = swing * np.clip(np.sin(phase), 0, None) * gain  # knee bends as its leg swings forward
            pose[:, 5 * 3] = swing * np.clip(-np.sin(phase), 0, None) * gain
            pose[:, 18 * 3 + 1] = -0.5 * swing * (1 - np.cos(phase))  # elbows
            pose[:, 19 * 3 + 1] = 0.5 * swing * (1 - np.cos(phase))
        jp = smpl_fk(pose, t)  # what 3DPW's jointPositions are: SMPL's joints of the poses
        uv = np.stack([opencv_project(jp[i], K, cams[i]) for i in range(n_frames)])
        op = realistic_poses2d(uv, rng, noise_px=DETECTION_NOISE_PX_AT_1920 * max(W, H) / 1920)
        poses.append(pose)
        trans.append(t)
        joints.append(jp.reshape(n_frames, 72))
        p2d.append(op)
    extra = {}
    if limb_flick:
        p60 = np.repeat(np.stack(poses), 2, axis=1)  # (S, 2N, 72), samples 2i are the images'
        p60[:, 1::2, 4 * 3] = limb_flick
        t60 = np.repeat(np.stack(trans), 2, axis=1)
        extra = {"poses_60Hz": list(p60), "trans_60Hz": list(t60), "img_frame_ids": 2 * np.arange(n_frames)}
    seq = {
        "sequence": name,
        "betas": [np.zeros(300) for _ in range(subjects)],
        "poses": poses,
        "trans": trans,
        "genders": ["m"] * subjects,
        "jointPositions": joints,
        "poses2d": p2d,
        "cam_poses": cams,
        "campose_valid": [
            np.ones(n_frames, bool) if valid is None else np.asarray(valid, bool) for _ in range(subjects)
        ],
        "cam_intrinsics": K,
        "img_frame_ids": np.arange(n_frames),
        **extra,
    }
    (root / "sequenceFiles" / split).mkdir(parents=True, exist_ok=True)
    path = root / "sequenceFiles" / split / f"{name}.pkl"
    path.write_bytes(dumps_py2(seq))  # as 3DPW's files are: Python 2 pickles
    img_dir = root / "imageFiles" / name
    img_dir.mkdir(parents=True, exist_ok=True)
    for i in range(n_frames):
        Image.fromarray(np.full((H, W, 3), 100 + i, np.uint8)).save(img_dir / f"image_{i:05d}.jpg")
    return path


def write_standing(
    root: Path,
    frames: int,
    width: int,
    swing: float = 0.5,
    split: str = "train",
    name: str = "standing",
    knee: float | None = None,
) -> None:
    """The standing scene as a 3DPW-format root: both people in view throughout, 1.8 m apart
    (T-posed arms span 1.7 m), the camera following their 2 cm a frame drift (the tests'
    fixture turns 5 degrees a frame, which takes them out of a 40-frame video), a landscape
    16:9 frame ``width`` px wide at 180 px focal per 480 px (head to feet in view)."""
    write_fixture(
        root,
        n_frames=frames,
        size=(width, round(width * 9 / 16)),
        subjects=2,
        focal=180.0 * width / 480,
        swing=swing,
        knee=knee,
        name=name,
        split=split,
        spacing=1.8,
        pan_deg=0.0,
        walk_m=-0.02,
        cam_x0=-0.9,
    )


def write_circling(root: Path, frames: int, swing: float = 0.5) -> None:
    """The circling scene: the fixture's own camera (5 degrees and 10 cm a frame), 96 x 128."""
    write_fixture(root, n_frames=frames, size=(96, 128), subjects=2, swing=swing)
