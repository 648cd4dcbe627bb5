"""One BlanketSet recording's motion (dissertation 5.3), generated in SMPL's convention.

A recording is 20 timings, one position change each (study.movements: one key pose per
timing, the protocol's cycle): the body holds key 0 at the start, and arrives at key k on
beat k, so the last change ends on beat 20, where the recording ends. The timing comes from
the recording's BPM (protocol range 30-120: 0.5-2 s). A person does not glide for the whole
timing: each change takes the last ``MOVE_S`` of its timing (or 80 % of a short timing)
along a minimum-jerk profile, the way people reach for a target; the pose is held between. Every repetition differs a little, from the recording's seed: each key's joint
rotations scaled by a factor near 1 and nudged by a few degrees, as a participant repeats
"consistently but not exactly" (5.3). Swinging legs lies on a side drawn from the seed, as
the protocol drew it at recording time; the other side is the key poses mirrored.

Poses are sampled at 60 Hz like 3DPW's IMU poses; the video frames are the even samples.
The world is the demo's: Y up, the mattress top at y = 0, the head toward -Z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from blanketgen.study.movements import MOVEMENT_KEYS, REST, _array, check_movement, key_track
from blanketgen.study.protocol import TIMINGS_PER_RECORDING

MOVE_S = 0.6  # how long one position change takes when the timing allows it
BPM_RANGE = (30, 120)  # 2 s to 0.5 s per timing
SIDES = ("left", "right")  # swinging legs: the side the participant lies on
# SMPL joints that swap under a left-right mirror (left first).
MIRROR_PAIRS = ((1, 2), (4, 5), (7, 8), (10, 11), (13, 14), (16, 17), (18, 19), (20, 21), (22, 23))


@dataclass(frozen=True)
class Motion:
    """poses_60 (N, 72) from beat 0 to the last beat, poses at the video's 30 Hz (the even
    samples), and how it was made."""

    poses_60: np.ndarray
    movement: int
    bpm: int
    timings: int
    side: str | None  # swinging legs only

    @property
    def poses(self) -> np.ndarray:
        return self.poses_60[::2]

    @property
    def timing_s(self) -> float:
        return 60.0 / self.bpm


def mirror(pose: np.ndarray) -> np.ndarray:
    """(..., 24, 3) axis-angle -> the same pose mirrored left-right (x -> -x): left and
    right joints swapped, each rotation's y and z components negated."""
    out = np.array(pose, dtype=np.float64)
    for a, b in MIRROR_PAIRS:
        out[..., [a, b], :] = out[..., [b, a], :]
    out[..., 1:] *= -1.0
    return out


def _varied(key: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A key as one repetition performs it: its departure from the resting pose (with the
    key's own root) scaled by ~N(1, 0.03), every joint it moves nudged by ~1.5 degrees; the
    resting pose itself is held as it is."""
    rest = _array(REST)
    rest[0] = key[0]
    moved = np.abs(key - rest).sum(axis=1) > 1e-6
    scale = float(np.clip(rng.normal(1.0, 0.03), 0.92, 1.08))
    out = rest + scale * (key - rest)
    out[moved] += rng.normal(0.0, np.deg2rad(1.5), (int(moved.sum()), 3))
    return out


def recording_motion(
    movement: int, bpm: int, seed: int = 0, timings: int = TIMINGS_PER_RECORDING, side: str | None = None
) -> Motion:
    """The 60 Hz poses of one recording of ``movement`` (1-8) at ``bpm``."""
    check_movement(movement)
    if not BPM_RANGE[0] <= bpm <= BPM_RANGE[1]:
        raise ValueError(f"bpm must be in {BPM_RANGE[0]}-{BPM_RANGE[1]} (0.5-2 s per timing), got {bpm}")
    if not 1 <= timings <= 1000:
        raise ValueError(f"timings must be in 1-1000, got {timings}")
    rng = np.random.default_rng([seed, movement, bpm])
    keys = [_array(k) for k in MOVEMENT_KEYS[movement]]
    if movement == 3:
        side = side or SIDES[int(rng.integers(2))]
        if side not in SIDES:
            raise ValueError(f"side must be left or right, got {side!r}")
        keys = keys if side == "left" else [mirror(k) for k in keys]  # the keys lie on the left side
    else:
        side = None
    # targets[k]: the pose arrived at on beat k (keys[0] where the recording starts).
    targets = np.stack([keys[0]] + [_varied(keys[t % len(keys)], rng) for t in range(1, timings + 1)])
    timing = 60.0 / bpm
    fps = 60.0
    t = np.arange(round(timings * timing * fps) + 1) / (fps * timing)  # in timings, beat 0 to beat `timings`
    return Motion(key_track(targets, t, min(MOVE_S / timing, 0.8)), movement, bpm, timings, side)
