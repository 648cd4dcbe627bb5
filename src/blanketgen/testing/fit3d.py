"""A Fit3D-layout root written from scratch, independently of blanketgen's reader: a standing
person (SMPL's kinematics on a T-pose skeleton, arms lowered, a slow knee), SMPL-X rotation
matrices, Human3.6M's 17 joints (then feet and hands) from SMPL's, level cameras round the
person through a strong Human3.6M lens, and the tests' own small mp4s."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.testing.scenes import TPOSE, smpl_fk
from blanketgen.video import write_video

SIZE = 128  # square frames, as Fit3D's
CAMERAS = {"50591643": 0.0, "58860488": 35.0}  # camera -> degrees round the person from square on
DISTANCE_M = 2.6
INTR = {"f": [[150.0, 151.0]], "c": [[63.2, 64.9]], "k": [[-0.4, 0.15, 0.0]], "p": [[0.004, -0.003]]}
# SMPL's rest frame (Y up, facing +Z) turned into Fit3D's world (Z up), facing -Y.
UPRIGHT = Rotation.from_euler("x", 90.0, degrees=True)
PELVIS = np.array([0.0, 0.0, 0.96])
# Fit3D's joints3d_25 (Human3.6M's 17, then feet and hands) from SMPL's 24: which SMPL joint each is.
H36M_FROM_SMPL = (-1, 2, 5, 8, 1, 4, 7, 6, 12, 15, 15, 16, 18, 20, 17, 19, 21, 11, 8, 10, 7, 20, 22, 21, 23)


def camera(degrees: float) -> tuple[np.ndarray, np.ndarray]:
    """(R world -> camera, the camera centre): level, looking at the person's pelvis height."""
    turn = Rotation.from_euler("z", degrees, degrees=True).as_matrix()
    # Square on: the camera stands on -Y looking along +Y, image x along world +X, image y down.
    R0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    centre = turn @ np.array([0.0, -DISTANCE_M, 0.9])
    return R0 @ turn.T, centre


def _smpl_joints(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 24, 3) joints and (n, 72) poses of a T-posed person standing upright, the arms
    lowered a little, in world metres."""
    pose = np.zeros((n, 72))
    pose[:, :3] = UPRIGHT.as_rotvec()
    pose[:, 16 * 3 + 2], pose[:, 17 * 3 + 2] = -0.6, 0.6  # shoulders down
    pose[:, 4 * 3] = 0.02 * np.arange(n)  # a slow knee
    return smpl_fk(pose, PELVIS - UPRIGHT.apply(TPOSE[0])[None].repeat(n, 0)), pose


def _rotations(rotvecs: np.ndarray) -> list:
    return Rotation.from_rotvec(rotvecs.reshape(-1, 3)).as_matrix().reshape(*rotvecs.shape[:-1], 3, 3).tolist()


def write_fit3d(root: Path, frames: int = 3, cameras: dict[str, float] = CAMERAS, action: str = "squat") -> None:
    """Subject s03 of subset train doing ``action`` for ``frames`` frames, seen by ``cameras``
    (name -> degrees round the person); each frame its own gray, each camera its own tint."""
    base = root / "train" / "s03"
    smpl, pose = _smpl_joints(frames)
    joints = smpl[:, [max(j, 0) for j in H36M_FROM_SMPL]]
    joints[:, 0] = smpl[:, [1, 2]].mean(axis=1)  # Human3.6M's pelvis: between the hips
    joints[:, 10] += UPRIGHT.apply([0.0, 0.12, 0.0])  # the head top above SMPL's head joint
    aa = pose.reshape(frames, 24, 3)
    still = np.zeros((frames, 1, 3))
    smplx = {
        "global_orient": _rotations(aa[:, :1]),
        "body_pose": _rotations(aa[:, 1:22]),
        "jaw_pose": _rotations(still),
        "leye_pose": _rotations(still),
        "reye_pose": _rotations(still),
        "left_hand_pose": _rotations(np.zeros((frames, 15, 3))),
        "right_hand_pose": _rotations(np.zeros((frames, 15, 3))),
        "transl": (smpl[:, 0] - [0.0, 0.0, 0.35]).tolist(),
        "betas": np.zeros((frames, 10)).tolist(),
        "expression": np.zeros((frames, 10)).tolist(),
    }
    for folder, data in (("smplx", smplx), ("joints3d_25", {"joints3d_25": joints.tolist()})):
        (base / folder).mkdir(parents=True, exist_ok=True)
        (base / folder / f"{action}.json").write_text(json.dumps(data))
    for k, (name, degrees) in enumerate(cameras.items()):
        R, centre = camera(degrees)
        cam = {
            "extrinsics": {"R": R.tolist(), "T": [centre.tolist()]},
            "intrinsics_w_distortion": INTR,
            "intrinsics_wo_distortion": {"f": INTR["f"][0], "c": INTR["c"][0]},
        }
        (base / "camera_parameters" / name).mkdir(parents=True, exist_ok=True)
        (base / "camera_parameters" / name / f"{action}.json").write_text(json.dumps(cam))
        (base / "videos" / name).mkdir(parents=True, exist_ok=True)
        video = [np.full((SIZE, SIZE, 3), (60 + 40 * i % 160, 90 + 50 * k % 160, 120), np.uint8) for i in range(frames)]
        write_video(base / "videos" / name / f"{action}.mp4", video, fps=50.0)
