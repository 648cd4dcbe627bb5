"""The 8 BlanketSet movements (dissertation 5.3) as SMPL pose sequences.

Each movement is a cycle of key poses, one per protocol timing (0.5-2 s in BlanketSet);
the body moves from one key to the next over a timing with an ease-in-out, so a cycle
lasts as many timings as the protocol gives one repetition (4 for foot to knee, 2 for knee
bend, ...). The keys follow the protocol's words, with joint angles chosen by hand:
they are for driving bodies (the fit benchmark, synthetic scenes), not measured from the
BlanketSet recordings.

SMPL's conventions (rest frame Y up, facing +Z, subject's left on +X): hip flexion is a
negative rotation about X, knee flexion a positive one, ankle plantar flexion positive
about X; the left elbow flexes about -Y, the right about +Y; the left shoulder lowers the
arm about -Z and raises it forward about -Y (mirrored on the right).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.study.protocol import MOVEMENTS

Key = dict[int, tuple[float, float, float]]  # SMPL joint -> axis-angle


def _turns(*turns: tuple[str, float]) -> tuple[float, float, float]:
    """A joint's rotation (the pelvis's: the body's orientation) after the given turns, each
    about the joint's own axes (intrinsic)."""
    r = Rotation.identity()
    for axis, angle in turns:
        r = r * Rotation.from_euler(axis, angle)
    x, y, z = r.as_rotvec()
    return (float(x), float(y), float(z))


FACE_UP = _turns(("x", -np.pi / 2))
FACE_DOWN = _turns(
    ("x", -np.pi / 2), ("y", np.pi)
)  # face up turned over about the body's long axis: the head stays at the bed's head
ON_SIDE = _turns(("x", -np.pi / 2), ("y", np.pi / 2))
ARMS_DOWN: Key = {16: (0.0, 0.0, -1.25), 17: (0.0, 0.0, 1.25), 18: (0.0, -0.15, 0.0), 19: (0.0, 0.15, 0.0)}
REST: Key = {0: FACE_UP, **ARMS_DOWN}


def _with(base: Key, **joints: tuple[float, float, float]) -> Key:
    out = dict(base)
    out.update({int(k[1:]): v for k, v in joints.items()})
    return out


def _leg(hip: int, flex: float, knee: float, ankle: float = 0.0, out_turn: float = 0.0) -> Key:
    side = 1.0 if hip == 1 else -1.0
    return {hip: (-flex, 0.0, side * out_turn), hip + 3: (knee, 0.0, 0.0), hip + 6: (ankle, 0.0, 0.0)}


_LEFT_FOOT_ON_RIGHT_KNEE = {**_leg(1, 0.9, 1.9, 0.3, -0.35)}
_RIGHT_FOOT_ON_LEFT_KNEE = {**_leg(2, 0.9, 1.9, 0.3, -0.35)}
_RIGHT_KNEE_UP = {**_leg(2, 1.0, 2.0, -0.6)}
_LEFT_KNEE_UP = {**_leg(1, 1.0, 2.0, -0.6)}
# Each hand on the opposite shoulder. The arm in front is raised more and bent less, so its
# forearm passes over the other's (axes 4 cm apart, its middle 4 cm higher); the protocol
# alternates which one is in front.
_RIGHT_IN_FRONT = {16: (0.0, -2.3, -0.1), 17: (0.0, 2.16, -0.49), 18: (0.0, -1.5, 0.0), 19: (0.0, 1.44, 0.0)}
_LEFT_IN_FRONT = {16: (0.0, -2.16, 0.49), 17: (0.0, 2.3, 0.1), 18: (0.0, -1.44, 0.0), 19: (0.0, 1.5, 0.0)}
_ARMS_UP = {16: (0.0, -np.pi / 2, 0.0), 17: (0.0, np.pi / 2, 0.0)}
_T_POSE_ARMS = {16: (0.0, 0.0, 0.0), 17: (0.0, 0.0, 0.0)}
# Belly-down spread: "arms and legs to the edges of the bed" (5.3.5). On SMPL's neutral
# skeleton these angles put the wrists and ankles 0.37 m from the body's middle, inside a
# 0.9 m mattress's edges (0.45 m) with room for each repetition's variation. The arms, at the
# sides (wrists at 0.33 m), open by 4 degrees to get there: raised any higher they would
# reach past the edge.
_SPREAD = {16: (0.0, 0.0, -1.18), 17: (0.0, 0.0, 1.18), 1: (0.0, 0.0, 0.4), 2: (0.0, 0.0, -0.4)}


def _lean(side: float) -> Key:
    """Leaning toward one side (side +1: the right), that elbow bent, the other arm
    stretched: the pelvis rolled and the spine bent toward it, both hands on the bed ~0.4 m
    either side of the body's middle (5.3.6: "the right forearm lying down on the bed", "both
    hands placed symmetrically on the sides"). The bent arm's upper arm is turned about its
    own axis so that the elbow folds in the bed's plane, the forearm pointing out beside the
    body rather than standing up toward the camera; the stretched arm, on the side the roll
    lifts, is swung back down to the bed."""
    spine = (0.0, 0.0, 0.1 * side)
    folded = _turns(("z", 1.25), ("x", -1.2))  # the right shoulder, its elbow bent; the left's is its mirror
    stretched = _turns(("x", 0.5), ("z", -1.45))  # the left shoulder, its arm straight; the right's, mirrored
    if side > 0:
        bent, straight = {17: folded, 19: (0.0, 1.2, 0.0)}, {16: stretched, 18: (0.0, -0.2, 0.0)}
    else:
        bent, straight = {16: _mirrored(folded), 18: (0.0, -1.2, 0.0)}, {17: _mirrored(stretched), 19: (0.0, 0.2, 0.0)}
    key = _with(REST, j0=_turns(("x", -np.pi / 2), ("y", -0.35 * side)), j3=spine, j6=spine, j9=spine)
    return {**key, **straight, **bent}


def _mirrored(rotvec: tuple[float, float, float]) -> tuple[float, float, float]:
    """A joint rotation mirrored left-right (x -> -x): its y and z components negated."""
    return (rotvec[0], -rotvec[1], -rotvec[2])


# One cycle of key poses per movement, one key per timing.
MOVEMENT_KEYS: dict[int, list[Key]] = {
    1: [REST, {**REST, **_LEFT_FOOT_ON_RIGHT_KNEE}, REST, {**REST, **_RIGHT_FOOT_ON_LEFT_KNEE}],
    2: [{**REST, **_RIGHT_KNEE_UP}, {**REST, **_LEFT_KNEE_UP}],
    3: [
        _with(ARMS_DOWN, j0=ON_SIDE, **{f"j{k}": v for k, v in {**_leg(1, 0.8, 1.57), **_leg(2, 0.3, 0.0)}.items()}),
        _with(ARMS_DOWN, j0=ON_SIDE, **{f"j{k}": v for k, v in {**_leg(1, 0.3, 0.0), **_leg(2, 0.8, 1.57)}.items()}),
    ],
    4: [REST, {**REST, **_RIGHT_IN_FRONT}, REST, {**REST, **_LEFT_IN_FRONT}],
    5: [_with(ARMS_DOWN, j0=FACE_DOWN), _with(_SPREAD, j0=FACE_DOWN)],
    6: [_lean(1.0), _lean(-1.0)],
    7: [REST, {**REST, **_ARMS_UP}, {**REST, **_T_POSE_ARMS}, {**REST, **_ARMS_UP}],
    8: [REST, {**REST, 7: (0.8, 0.0, 0.0), 8: (0.8, 0.0, 0.0)}],
}


def _array(key: Key) -> np.ndarray:
    out = np.zeros((24, 3))
    for j, v in key.items():
        out[j] = v
    return out


def check_movement(movement: int) -> None:
    if movement not in MOVEMENT_KEYS:
        raise ValueError(
            f"movement must be one of 1-8 ({', '.join(f'{k} {v}' for k, v in MOVEMENTS.items())}), got {movement!r}"
        )


def min_jerk(s: np.ndarray) -> np.ndarray:
    """0 -> 1 over s in [0, 1] with zero velocity and acceleration at both ends: the
    profile of a human reach, used for every position change."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def key_track(targets: np.ndarray, t: np.ndarray, move: float = 1.0) -> np.ndarray:
    """(n, 72) poses at times ``t`` (in timings) through key poses ``targets`` (K + 1, 24, 3),
    arriving at targets[k] on beat k: each change takes the last ``move`` of its timing
    (1: the whole timing) and the pose is held before it."""
    i = np.minimum(np.floor(t).astype(int), len(targets) - 2)
    s = min_jerk((t - i - (1.0 - move)) / move)[:, None, None]
    a, b = targets[i], targets[i + 1]
    return (a + s * (b - a)).reshape(len(t), 72)


def movement_poses(movement: int, frames: int, fps: float = 30.0, timing_s: float = 1.0) -> np.ndarray:
    """(frames, 72) SMPL poses of BlanketSet movement ``movement`` (1-8), the cycle repeated,
    each change over a whole timing (synth.motion makes whole recordings, with holds and
    per-repetition variation)."""
    check_movement(movement)
    if not 0.1 <= timing_s <= 10.0:
        raise ValueError(f"timing_s must be within 0.1-10 s, got {timing_s!r}")
    keys = [_array(k) for k in MOVEMENT_KEYS[movement]]
    t = np.arange(frames) / (fps * timing_s)  # in timings
    targets = (
        np.stack([keys[k % len(keys)] for k in range(int(np.floor(t[-1])) + 2)]) if frames else np.zeros((2, 24, 3))
    )
    return key_track(targets, t)


def sampled_poses(n: int, seed: int = 0) -> np.ndarray:
    """(n, 72) poses across SMPL's joint ranges, not a movement: each joint turned by up to
    ~70 degrees about a random axis, knees and elbows bending the one way they bend, any
    global orientation. For exercising a body model away from the protocol's poses."""
    rng = np.random.default_rng(seed)
    p = rng.normal(0, 0.45, (n, 24, 3))
    p[:, 0] = rng.normal(0, 1.0, (n, 3))
    p[:, [4, 5], 0] = rng.uniform(0, 2.2, (n, 2))  # knee flexion
    p[:, [4, 5], 1:] *= 0.1
    p[:, 18, 1], p[:, 19, 1] = -rng.uniform(0, 2.2, n), rng.uniform(0, 2.2, n)  # elbow flexion
    return p.reshape(n, 72)
