"""The four hand positions of BlanketSet's protocol (dissertation 5.2.3.4) on anny's finger bones.

SMPL's 24 joints end at the hand (joints 22 / 23, the middle finger's knuckle), so the hand
position is not part of the ground truth: it is metadata, and only a body with finger
bones (anny) shows it. anny's hand is a thumb (finger1) and four fingers (finger2 index ..
finger5 little), three segments each (``fingerK-1`` at the knuckle to ``fingerK-3``).

Each segment turns about its own bone axes: local X flexes it toward the palm, local Z
spreads it sideways. Measured on anny's rig (T-pose, palms down): +X on finger3-1 moves the
middle finger's tip down and inward on both hands, on the thumb toward the index's base;
+Z moves a left finger toward the thumb and a right finger away from it, so the spread is
mirrored on the right. The angles (degrees) are each position's look, checked on renders of
anny's hand rather than measured on people: a relaxed hand rests a little curled; the fist
flexes the knuckles 65, the middle joints 80 and the tips 45 degrees, which closes anny's
fingers onto its palm; spread fingers fan 15-30 degrees, touching ones close 4-8 degrees.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# position -> per finger (1 thumb .. 5 little): (flexion of segments 1, 2, 3, spread of segment 1)
HAND_POSITIONS: dict[str, dict[int, tuple[float, float, float, float]]] = {
    "relaxed": {1: (5, 8, 8, 0), 2: (14, 18, 8, 0), 3: (16, 20, 8, 0), 4: (18, 22, 10, 0), 5: (20, 24, 10, 0)},
    "fingers spread": {1: (0, 0, 0, 25), 2: (0, 0, 0, 15), 3: (0, 0, 0, 0), 4: (0, 0, 0, -15), 5: (0, 0, 0, -30)},
    "fingers stretched touching": {
        1: (0, 0, 0, -8),
        2: (0, 0, 0, -4),
        3: (0, 0, 0, 0),
        4: (0, 0, 0, 4),
        5: (0, 0, 0, 8),
    },
    "closed fist": {
        1: (20, 35, 35, -15),
        2: (65, 80, 45, 0),
        3: (65, 80, 45, 0),
        4: (65, 80, 45, 0),
        5: (65, 80, 45, 0),
    },
}


def check_hand(position: object) -> None:
    if position is not None and (not isinstance(position, str) or position not in HAND_POSITIONS):
        raise ValueError(f"hand position {position!r}: allowed {', '.join(HAND_POSITIONS)}")


def finger_rotations(position: str, labels: list[str]) -> dict[int, np.ndarray]:
    """Bone index -> (3, 3) rotation in that bone's own frame, for both hands."""
    check_hand(position)
    out = {}
    for finger, (f1, f2, f3, spread) in HAND_POSITIONS[position].items():
        for side, mirror in (("L", 1.0), ("R", -1.0)):
            for seg, flex in zip((1, 2, 3), (f1, f2, f3), strict=True):
                z = mirror * spread if seg == 1 else 0.0
                if flex or z:
                    out[labels.index(f"finger{finger}-{seg}.{side}")] = Rotation.from_euler(
                        "xz", [flex, z], degrees=True
                    ).as_matrix()
    return out


def apply_hand(D: np.ndarray, rest: np.ndarray, parents: list[int], turns: dict[int, np.ndarray]) -> np.ndarray:
    """Bone world orientations D (N, B, 3, 3) with the finger segments turned: each turned
    bone, and every bone below it, keeps its rest orientation relative to its parent times
    its own turn (parents come before children in anny's bone order)."""
    if not turns:
        return D
    D = D.copy()
    moved = set()
    for i in range(len(parents)):
        p = parents[i]
        if i in turns or p in moved:
            D[:, i] = D[:, p] @ (rest[p].T @ rest[i]) @ turns.get(i, np.eye(3))
            moved.add(i)
    return D
