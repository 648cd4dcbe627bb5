"""SMPL's skeleton without SMPL's files: the rest joints, forward kinematics, and the rest
skeleton recovered from a sequence's own poses and joints (pure numpy).

3DPW's ``jointPositions`` are SMPL forward kinematics of the sequence's ``poses`` on the
subject's rest skeleton (SMPL's template joints moved by the subject's betas). Given both,
that rest skeleton can be read back exactly, frame by frame: every bone's rest offset is
its posed offset turned back by its parent's world rotation. The body model is fitted to
that skeleton, so the mesh pivots where the data's joints do.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.body.joints import SMPL_PARENTS

# SMPL-neutral rest skeleton (metres, SMPL's rest frame: Y up, facing +Z, subject's left
# on +X): the joints of SMPL's neutral template (J_regressor applied to v_template,
# basicModel_neutral_lbs_10_207_0_v1.0.0), rounded to 1 cm and made left/right symmetric,
# with the pelvis at the template's J0 to 0.1 mm (docs/validation.md compares it with a
# public SMPL-H T-pose listing). Used for the demo's and the tests' ``jointPositions`` and
# as the body's skeleton when a sequence gives poses but no joints.
SMPL_NEUTRAL_REST = np.array(
    [
        [-0.0022, -0.2408, 0.0286],
        [0.07, -0.33, 0.02],
        [-0.07, -0.33, 0.02],
        [0.0, -0.13, 0.0],  # hips, spine1
        [0.11, -0.71, 0.02],
        [-0.11, -0.71, 0.02],
        [0.0, 0.0, 0.03],  # knees, spine2
        [0.07, -1.11, -0.02],
        [-0.07, -1.11, -0.02],
        [0.0, 0.05, 0.03],  # ankles, spine3
        [0.12, -1.17, 0.1],
        [-0.12, -1.17, 0.1],
        [0.0, 0.27, 0.0],  # feet, neck
        [0.08, 0.18, 0.0],
        [-0.08, 0.18, 0.0],
        [0.0, 0.34, 0.05],  # collars, head
        [0.18, 0.21, -0.01],
        [-0.18, 0.21, -0.01],  # shoulders
        [0.44, 0.19, -0.03],
        [-0.44, 0.19, -0.03],  # elbows
        [0.7, 0.2, -0.01],
        [-0.7, 0.2, -0.01],  # wrists
        [0.78, 0.19, -0.01],
        [-0.78, 0.19, -0.01],  # hands
    ]
)
SMPL_NEUTRAL_J0 = SMPL_NEUTRAL_REST[0].copy()


def world_rotations(poses: np.ndarray) -> np.ndarray:
    """(N, 72) axis-angle -> (N, 24, 3, 3) world rotations G_j = G_parent R_j."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 24, 3)
    local = Rotation.from_rotvec(poses.reshape(-1, 3)).as_matrix().reshape(poses.shape[0], 24, 3, 3)
    world = np.empty_like(local)
    for j, p in enumerate(SMPL_PARENTS):
        world[:, j] = local[:, j] if p < 0 else world[:, p] @ local[:, j]
    return world


def forward_kinematics(poses: np.ndarray, trans: np.ndarray, rest: np.ndarray = SMPL_NEUTRAL_REST) -> np.ndarray:
    """(N, 72) poses, (N, 3) trans -> (N, 24, 3) world joints, as SMPL places them: the root
    turns about its own rest position, then ``trans`` is added."""
    G = world_rotations(poses)
    out = np.empty((G.shape[0], 24, 3))
    for j, p in enumerate(SMPL_PARENTS):
        out[:, j] = rest[j] if p < 0 else out[:, p] + G[:, p] @ (rest[j] - rest[p])
    return out + np.asarray(trans, dtype=np.float64).reshape(-1, 1, 3)


def rest_skeleton(poses: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """(N, 72) poses and the (N, 24, 3) joints they produced -> (24, 3) rest joints, root at
    the origin: each bone's posed offset turned back by its parent's world rotation, the
    median over frames (robust to a few frames whose joints were smoothed or interpolated)."""
    G = world_rotations(poses)
    j = np.asarray(joints, dtype=np.float64).reshape(-1, 24, 3)
    rest = np.zeros((24, 3))
    for c, p in enumerate(SMPL_PARENTS):
        if p >= 0:
            offsets = np.einsum("nji,nj->ni", G[:, p], j[:, c] - j[:, p])  # G^T (J_c - J_p)
            rest[c] = rest[p] + np.median(offsets, axis=0)
    return rest
