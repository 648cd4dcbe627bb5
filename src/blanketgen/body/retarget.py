"""SMPL pose -> anny bone orientations (pure numpy).

SMPL gives each of its 24 joints a rotation relative to its parent, in the world axes of
its rest T-pose (Y up, facing +Z). Chaining them gives each joint's world rotation G_j,
which turns the T-pose segment below that joint into its posed direction. anny's rest
skeleton is an A-pose in Z-up axes facing -Y, so each anny bone b gets

    G_b = A G_j(b) A^T C_b

with A the axis change (x, y, z)_smpl -> (x, -z, y)_anny, j(b) the SMPL joint that drives
b, and C_b the rest offset that turns anny's rest segment (its A-pose arms, its legs a
little apart) onto the same segment of the subject's SMPL rest skeleton (segment_offsets).
anny's 'world-orient' parameterisation then takes D_b = G_b R_b (R_b the rest bone
orientation) as each bone's world orientation. conformed_heads moves anny's rest bones
onto the subject's joints, so that posed they follow SMPL's kinematics.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.body.joints import SMPL_PARENTS
from blanketgen.body.skeleton import world_rotations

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
    "root",
    "upperleg01.L",
    "upperleg01.R",
    "spine04",
    "lowerleg01.L",
    "lowerleg01.R",
    "spine02",
    "foot.L",
    "foot.R",
    "spine01",
    "toe3-1.L",
    "toe3-1.R",
    "neck01",
    "clavicle.L",
    "clavicle.R",
    "head",
    "upperarm01.L",
    "upperarm01.R",
    "lowerarm01.L",
    "lowerarm01.R",
    "wrist.L",
    "wrist.R",
    "finger3-1.L",
    "finger3-1.R",
)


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


# The SMPL joint that ends the segment each joint drives; joints absent here (pelvis,
# toes, head, hands) end no segment of their own: the pelvis keeps anny's direction, the
# others take their parent joint's offset.
CHAIN_END = {
    1: 4,
    2: 5,
    4: 7,
    5: 8,
    7: 10,
    8: 11,
    3: 6,
    6: 9,
    9: 12,
    12: 15,
    13: 16,
    14: 17,
    16: 18,
    17: 19,
    18: 20,
    19: 21,
    20: 22,
    21: 23,
}
# Joints left where anny has them (relative to their parent joint) when anny is moved
# onto a subject's skeleton. SMPL's toe and hand joints are regressed points on its mesh,
# not pivots: moving one of them would pull one toe or finger away from the others.
EXTREMITIES = (10, 11, 22, 23)
# The torso's inner joints (spine, neck, collars) sit at other heights in anny's rig than
# in SMPL's. Its bones are moved onto them, but its mesh is not: moving the mesh with them
# would squash and stretch the torso between them for joints no blanket or label sees. The
# limbs and the head move, mesh and all, so they pivot where the subject's do.
TORSO = (3, 6, 9, 12, 13, 14)


def segment_offsets(bone_labels: list[str], rest_heads: np.ndarray, skeleton: np.ndarray) -> np.ndarray:
    """(B, 3, 3) offsets C_b: each SMPL segment of anny's rest skeleton (an A-pose, legs a
    little apart) turned onto the same segment of the SMPL rest skeleton ``skeleton``
    ((24, 3), SMPL axes), every bone a joint drives sharing its joint's offset; the joints
    that end no segment (toes, head) share their parent's, so a foot's toes turn with it."""
    joint_heads = rest_heads[[bone_labels.index(b) for b in SMPL_JOINT_BONES]]
    per_joint = np.tile(np.eye(3), (24, 1, 1))
    for j, p in enumerate(SMPL_PARENTS):  # parents first
        if j in CHAIN_END:
            end = CHAIN_END[j]
            per_joint[j] = minimal_rotation(
                joint_heads[end] - joint_heads[j], A_SMPL_TO_ANNY @ (skeleton[end] - skeleton[j])
            )
        elif p >= 0:  # toes, head: turned with the foot or neck they hang from
            per_joint[j] = per_joint[p]
    return per_joint[[driver_joint(b) for b in bone_labels]]


def aligned_joints(bone_labels: list[str], rest_heads: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(24, 3) where anny's SMPL joint bones are at SMPL's zero pose (its rest segments
    turned by ``offsets``), in anny axes: what its skeleton looks like next to the subject's."""
    index = [bone_labels.index(b) for b in SMPL_JOINT_BONES]
    pos = np.empty((24, 3))
    for j, p in enumerate(SMPL_PARENTS):
        pos[j] = (
            rest_heads[index[j]]
            if p < 0
            else pos[p] + offsets[index[p]] @ (rest_heads[index[j]] - rest_heads[index[p]])
        )
    return pos


def conformed_heads(
    bone_labels: list[str], bone_parents: list[int], rest_heads: np.ndarray, offsets: np.ndarray, skeleton: np.ndarray
) -> np.ndarray:
    """(B, 3) anny rest bone heads moved so that, posed through ``offsets`` at SMPL's zero
    pose, each joint bone not in EXTREMITIES sits where ``skeleton`` ((24, 3), SMPL axes) has
    that joint relative to the pelvis; posed, such a joint then follows SMPL's kinematics
    exactly as long as its parents are moved too (a kept parent pivots at anny's place).

    Bones between two joint bones (upperleg02 between hip and knee) move by the blend of
    their ends' moves, by where they lie along the segment; bones past the last joint bone
    of a chain (fingers, toes, eyes) move with it.
    """
    index = {b: bone_labels.index(b) for b in SMPL_JOINT_BONES}
    joint_of = {index[b]: j for j, b in enumerate(SMPL_JOINT_BONES)}
    root = index["root"]
    moved = {root: rest_heads[root].copy()}
    pos = {0: rest_heads[root].copy()}  # zero-pose positions of the moved skeleton
    for j, p in enumerate(SMPL_PARENTS):
        if p < 0:
            continue
        bj, bp = index[SMPL_JOINT_BONES[j]], index[SMPL_JOINT_BONES[p]]
        if j in EXTREMITIES:
            local = rest_heads[bj] - rest_heads[bp]
        else:
            target = pos[0] + A_SMPL_TO_ANNY @ (skeleton[j] - skeleton[0])
            local = offsets[bp].T @ (target - pos[p])
        moved[bj] = moved[bp] + local
        pos[j] = pos[p] + offsets[bp] @ local
    delta = np.zeros_like(rest_heads)
    for b, m in moved.items():
        delta[b] = m - rest_heads[b]
    children: dict[int, list[int]] = {}
    for b, p in enumerate(bone_parents):
        children.setdefault(p, []).append(b)

    def joint_below(b: int) -> int | None:
        """The one joint bone reached from b going down without passing another, if one."""
        found, stack = [], list(children.get(b, []))
        while stack:
            c = stack.pop()
            if c in joint_of:
                found.append(c)
            else:
                stack.extend(children.get(c, []))
        return found[0] if len(found) == 1 else None

    for b in range(len(bone_labels)):  # parents come before children in anny's bone order
        if b in joint_of:
            continue
        above = bone_parents[b]
        while above not in joint_of:
            above = bone_parents[above]
        below = joint_below(b)
        if below is None:
            delta[b] = delta[above]
            continue
        seg = rest_heads[below] - rest_heads[above]
        t = float(
            np.clip(np.dot(rest_heads[b] - rest_heads[above], seg) / max(float(np.dot(seg, seg)), 1e-12), 0.0, 1.0)
        )
        delta[b] = (1.0 - t) * delta[above] + t * delta[below]
    return rest_heads + delta


def anny_world_orientations(
    poses: np.ndarray, bone_labels: list[str], rest_rotations: np.ndarray, offsets: np.ndarray
) -> np.ndarray:
    """(N, 72) SMPL poses -> (N, B, 3, 3) anny bone world orientations D_b = G_b R_b."""
    G_smpl = world_rotations(poses)
    A = A_SMPL_TO_ANNY
    G_anny = A @ G_smpl @ A.T  # (N, 24, 3, 3)
    drivers = np.array([driver_joint(b) for b in bone_labels])
    return G_anny[:, drivers] @ offsets[None] @ rest_rotations[None]
