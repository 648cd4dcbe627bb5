"""Is this a person? Checks on a subject's joints before a body is fitted to them.

Degenerate input otherwise passes silently: joints all at one point give a tiny body and
"augmented" frames with nothing under the blanket. The limits are loose on purpose (any
adult or child of walking age passes) and catch only what cannot be a human skeleton.
"""

from __future__ import annotations

import itertools

import numpy as np

MIN_SPREAD_M = 0.05  # joints closer together than this all lie at one point
STATURE_RANGE_M = (0.9, 2.4)
MAX_LEFT_RIGHT_RATIO = 1.33  # the longer of a left/right bone pair over the shorter
# Left/right bone pairs in SMPL's joint order: thigh, shin, upper arm, forearm.
BONE_PAIRS = (((1, 4), (2, 5)), ((4, 7), (5, 8)), ((16, 18), (17, 19)), ((18, 20), (19, 21)))
_TRUNK = (0, 3, 6, 9, 12, 15)  # pelvis, spines, neck, head
_HEAD_AND_FOOT_M = 0.18  # above the head joint, below the ankle: a standing person's stature


def _length(j: np.ndarray, a: int, b: int) -> np.ndarray:
    return np.linalg.norm(j[:, a] - j[:, b], axis=-1)


def stature_m(joints: np.ndarray) -> float:
    """(N, 24, 3) -> median standing height from bone lengths (pose-independent)."""
    j = np.asarray(joints, dtype=np.float64)
    legs = [_length(j, 0, h) + _length(j, h, k) + _length(j, k, a) for h, k, a in ((1, 4, 7), (2, 5, 8))]
    trunk = sum(_length(j, a, b) for a, b in itertools.pairwise(_TRUNK))
    return float(np.median((legs[0] + legs[1]) / 2 + trunk + _HEAD_AND_FOOT_M))


def skeleton_problem(joints: np.ndarray) -> str | None:
    """What makes (N, 24, 3) joints implausible as a person, or None."""
    j = np.asarray(joints, dtype=np.float64)
    spread = np.median(np.linalg.norm(j - j.mean(axis=1, keepdims=True), axis=-1).max(axis=1))
    if not np.isfinite(spread) or spread < MIN_SPREAD_M:
        return f"all 24 joints within {1000 * spread:.0f} mm of one point"
    h = stature_m(j)
    if not STATURE_RANGE_M[0] <= h <= STATURE_RANGE_M[1]:
        return f"a {h:.2f} m tall person (allowed {STATURE_RANGE_M[0]}-{STATURE_RANGE_M[1]} m)"
    for (l_bone, r_bone), name in zip(BONE_PAIRS, ("thigh", "shin", "upper arm", "forearm"), strict=True):
        lv, rv = float(np.median(_length(j, *l_bone))), float(np.median(_length(j, *r_bone)))
        ratio = max(lv, rv) / max(min(lv, rv), 1e-9)
        if ratio > MAX_LEFT_RIGHT_RATIO:
            return f"left and right {name} of {1000 * lv:.0f} and {1000 * rv:.0f} mm"
    return None
