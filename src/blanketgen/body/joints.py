"""Joint sets and the maps between them (SMPL 24, Human3.6M 17, COCO 17, OpenPose 18)."""

from __future__ import annotations

import numpy as np

SMPL24 = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hand",
    "right_hand",
)
SMPL_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)

H36M17 = (
    "Pelvis",
    "L_Hip",
    "L_Knee",
    "L_Ankle",
    "R_Hip",
    "R_Knee",
    "R_Ankle",
    "Torso",
    "Neck",
    "Nose",
    "Head",
    "L_Shoulder",
    "L_Elbow",
    "L_Wrist",
    "R_Shoulder",
    "R_Elbow",
    "R_Wrist",
)
# The SMPL joint each Human3.6M joint is read from (h36m_from_smpl; Torso, Nose and Head
# are derived from spine and head joints, and take 9 and 15's visibility).
H36M17_SMPL = (0, 1, 4, 7, 2, 5, 8, 9, 12, 15, 15, 16, 18, 20, 17, 19, 21)
# HybrIK's 14 evaluation joints, as indices into H36M17.
H36M_EVAL14 = (6, 5, 4, 1, 2, 3, 16, 15, 14, 11, 12, 13, 8, 10)

COCO17 = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)
COCO_SKELETON = [
    [16, 14],
    [14, 12],
    [17, 15],
    [15, 13],
    [12, 13],
    [6, 12],
    [7, 13],
    [6, 7],
    [6, 8],
    [7, 9],
    [8, 10],
    [9, 11],
    [2, 3],
    [1, 2],
    [1, 3],
    [2, 4],
    [3, 5],
    [4, 6],
    [5, 7],
]

# OpenPose-18 (3DPW's poses2d): the SMPL joint each one is read from, -1 where SMPL has none.
OPENPOSE18_FROM_SMPL = (15, 12, 17, 19, 21, 16, 18, 20, 2, 5, 8, 1, 4, 7, -1, -1, -1, -1)


def h36m_from_smpl(j: np.ndarray) -> np.ndarray:
    """(..., 24, 3) SMPL joints -> (..., 17, 3) Human3.6M joints, approximately.

    The exact H36M joints come from a vertex regressor (HybrIK's J_regressor_h36m.npy)
    applied to the SMPL mesh; that file is not ours to ship. The SMPL path uses it when
    the user puts it in --smpl-dir; otherwise this skeleton map is used: hips, knees,
    ankles, shoulders, elbows and wrists coincide within a few cm; Torso is spine2+spine3
    midway, Nose and Head are extrapolated along neck -> head.
    """
    j = np.asarray(j, dtype=np.float64)
    up = j[..., 15, :] - j[..., 12, :]
    out = j[..., list(H36M17_SMPL), :].copy()
    out[..., 7, :] = 0.5 * (j[..., 6, :] + j[..., 9, :])  # Torso
    out[..., 9, :] = j[..., 15, :] + 0.3 * up  # Nose
    out[..., 10, :] = j[..., 15, :] + 0.9 * up  # Head
    return out


# COCO's body keypoints (shoulders to ankles) as SMPL joints.
COCO_BODY_FROM_SMPL = (16, 17, 18, 19, 20, 21, 1, 2, 4, 5, 7, 8)


def coco_from_smpl(j: np.ndarray) -> np.ndarray:
    """(..., 24, 3) SMPL joints -> (..., 17, 3) COCO keypoints (face points from the head,
    without knowing which way the face looks: a fallback only)."""
    j = np.asarray(j, dtype=np.float64)
    up = j[..., 15, :] - j[..., 12, :]
    lateral = j[..., 16, :] - j[..., 17, :]
    lateral = lateral / np.maximum(np.linalg.norm(lateral, axis=-1, keepdims=True), 1e-9)
    head = j[..., 15, :] + 0.3 * up
    face = [
        head,
        head + 0.035 * lateral + 0.1 * up,
        head - 0.035 * lateral + 0.1 * up,
        head + 0.075 * lateral,
        head - 0.075 * lateral,
    ]
    body = [j[..., k, :] for k in COCO_BODY_FROM_SMPL]
    return np.stack(face + body, axis=-2)
