"""SMPL pose -> anny bone orientations (pure numpy).

SMPL gives each of its 24 joints a rotation relative to its parent, in the world axes of
its rest T-pose (Y up, facing +Z). Chaining them gives each joint's world rotation G_j,
which turns the T-pose segment below that joint into its posed direction. anny's rest
skeleton is an A-pose in Z-up axes facing -Y, so each anny bone b gets

    G_b = A G_j(b) A^T C_b

with A the axis change (x, y, z)_smpl -> (x, -z, y)_anny, j(b) the SMPL joint that drives
b, and C_b the rest offset that turns anny's rest bone into SMPL's T-pose direction (only
the arms differ noticeably: A-pose vs T-pose). anny's 'world-orient' parameterisation
then takes D_b = G_b R_b (R_b the rest bone orientation) as each bone's world orientation.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.body.joints import SMPL_PARENTS

# x_anny = A x_smpl
A_SMPL_TO_ANNY = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _side(name: str, left: int, right: int) -> int:
    return left if name.endswith(".L") else right


def driver_joint(bone: str) -> int:
    """The SMPL joint whose world rotation moves anny bone ``bone``."""
    base = bone.split(".")[0]
    if bone == "root" or base == "pelvis":
        return 0
    if base.startswith("upperleg"):
        return _side(bone, 1, 2)
    if base.startswith("lowerleg"):
        return _side(bone, 4, 5)
    if base == "foot":
        return _side(bone, 7, 8)
    if base.startswith("toe"):
        return _side(bone, 10, 11)
    spine = {"spine05": 0, "spine04": 3, "spine03": 3, "spine02": 6, "spine01": 9}
    if base in spine:
        return spine[base]
    if base.startswith("neck"):
        return 12
    if base in ("head", "eye"):
        return 15
    if base in ("clavicle", "shoulder01"):
        return _side(bone, 13, 14)
    if base.startswith("upperarm"):
        return _side(bone, 16, 17)
    if base.startswith("lowerarm"):
        return _side(bone, 18, 19)
    if base in ("wrist",) or base.startswith(("finger", "metacarpal")):
        return _side(bone, 20, 21)
    raise KeyError(f"no SMPL joint drives anny bone '{bone}'")


# SMPL joint -> anny bone whose head is that joint.
SMPL_JOINT_BONES = (
    "root", "upperleg01.L", "upperleg01.R", "spine04", "lowerleg01.L", "lowerleg01.R", "spine02",
    "foot.L", "foot.R", "spine01", "toe3-1.L", "toe3-1.R", "neck01", "clavicle.L", "clavicle.R",
    "head", "upperarm01.L", "upperarm01.R", "lowerarm01.L", "lowerarm01.R", "wrist.L", "wrist.R",
    "finger3-1.L", "finger3-1.R",
)


def smpl_world_rotations(poses: np.ndarray) -> np.ndarray:
    """(N, 72) axis-angle -> (N, 24, 3, 3) world rotations G_j = G_parent R_j."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 24, 3)
    local = Rotation.from_rotvec(poses.reshape(-1, 3)).as_matrix().reshape(poses.shape[0], 24, 3, 3)
    world = np.empty_like(local)
    for j, p in enumerate(SMPL_PARENTS):
        world[:, j] = local[:, j] if p < 0 else world[:, p] @ local[:, j]
    return world


def minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation turning direction a into direction b (3x3)."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    s, c = np.linalg.norm(v), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * axis / np.linalg.norm(axis)).as_matrix()
    return Rotation.from_rotvec(v / s * np.arctan2(s, c)).as_matrix()


def rest_offsets(bone_labels: list[str], bone_parents: list[int], rest_heads: np.ndarray) -> np.ndarray:
    """(B, 3, 3) offsets C_b: anny A-pose arms -> SMPL T-pose arms (horizontal, straight).

    Each arm bone's rest direction (its head to its child's head) is turned onto the
    lateral axis, +X for .L and -X for .R in anny axes; wrist and hand bones take their
    forearm's offset so the hand stays in line with it, as in SMPL's T-pose.
    """
    index = {n: i for i, n in enumerate(bone_labels)}
    C = np.tile(np.eye(3), (len(bone_labels), 1, 1))
    for side, lateral in ((".L", np.array([1.0, 0, 0])), (".R", np.array([-1.0, 0, 0]))):
        chain = [f"upperarm01{side}", f"upperarm02{side}", f"lowerarm01{side}", f"lowerarm02{side}", f"wrist{side}"]
        for a, b in itertools.pairwise(chain):
            C[index[a]] = minimal_rotation(rest_heads[index[b]] - rest_heads[index[a]], lateral)
        forearm = C[index[f"lowerarm02{side}"]]
        for i, name in enumerate(bone_labels):
            if name.endswith(side) and (name.startswith(("wrist", "finger", "metacarpal"))):
                C[i] = forearm
    return C


def anny_world_orientations(poses: np.ndarray, bone_labels: list[str], rest_rotations: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(N, 72) SMPL poses -> (N, B, 3, 3) anny bone world orientations D_b = G_b R_b."""
    G_smpl = smpl_world_rotations(poses)
    A = A_SMPL_TO_ANNY
    G_anny = A @ G_smpl @ A.T  # (N, 24, 3, 3)
    drivers = np.array([driver_joint(b) for b in bone_labels])
    return G_anny[:, drivers] @ offsets[None] @ rest_rotations[None]
