"""The blanket-free twin (the same subject's recording of the same movement without a
blanket) as a prior for the joints a blanket covers.

The two recordings are aligned in time by dynamic time warping on the joints both show
(head, shoulders, the arms under a half blanket), or from the protocol's tempo (beats per
minute and first beat of each) where those joints hardly move (a full blanket over a leg
movement); then the twin's keypoints are registered onto the recording by one similarity
transform fitted on the visible joints' mean positions over the aligned frames (the camera
and the bed stay put, so one fit over all frames is steadier than one per frame from a few
head points)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VISIBLE_CANDIDATES = tuple(range(11))  # COCO-17 head (0-4), shoulders (5, 6), arms (7-10): above the blanket
SEEN_FRACTION = 0.5  # a joint counts as shown when the model is sure of it in this share of frames
MOTION_MIN = 0.05  # shoulder widths: visible joints moving less than this (std over time) say nothing of time
MIN_JOINTS = 2  # a similarity transform needs two points
STILL_PX = 2.0  # a joint's motion (std over time) below which it counts as still in the registration


class TwinError(ValueError):
    """A twin that cannot serve as asked: the message names the file."""


@dataclass(frozen=True)
class Tempo:
    """One recording's protocol timing: beats per minute and when the first beat falls (s)."""

    bpm: float
    first_beat_s: float = 0.0


def dtw(a: np.ndarray, b: np.ndarray) -> list[tuple[int, int]]:
    """The warping path (i, j) of least summed Euclidean distance between sequences a (T1, D)
    and b (T2, D), from (0, 0) to (T1 - 1, T2 - 1), steps (1, 0), (0, 1), (1, 1); NaN
    features are left out of a distance."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    diff = a[:, None, :] - b[None, :, :]
    cost = np.sqrt(np.nansum(diff**2, axis=2))
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        row, prev, c = acc[i], acc[i - 1], cost[i - 1]
        diag = np.minimum(prev[:-1], prev[1:])  # from (i-1, j-1) or (i-1, j)
        for j in range(1, m + 1):
            row[j] = c[j - 1] + min(diag[j - 1], row[j - 1])
    path = [(n - 1, m - 1)]
    i, j = n, m
    while (i, j) != (1, 1):
        steps = ((i - 1, j - 1), (i - 1, j), (i, j - 1))
        i, j = min(steps, key=lambda s: acc[s])
        path.append((i - 1, j - 1))
    return path[::-1]


def path_to_index(path: list[tuple[int, int]], n: int) -> np.ndarray:
    """A warping path -> for each of the first sequence's n frames, the second's frame (the
    mean of the frames matched to it, fractional)."""
    sums, counts = np.zeros(n), np.zeros(n)
    for i, j in path:
        sums[i] += j
        counts[i] += 1
    return sums / np.maximum(counts, 1)


def tempo_index(n: int, fps: float, tempo: Tempo, twin_fps: float, twin_tempo: Tempo) -> np.ndarray:
    """Each of n frames -> the twin's frame at the same beat (fractional)."""
    beats = (np.arange(n) / fps - tempo.first_beat_s) * tempo.bpm / 60.0
    return (twin_tempo.first_beat_s + beats * 60.0 / twin_tempo.bpm) * twin_fps


def shown_joints(confidence: np.ndarray, twin_confidence: np.ndarray, threshold: float) -> list[int]:
    """The head/shoulder/arm joints both recordings' model is sure of in most frames."""
    sure = (confidence >= threshold).mean(axis=0) >= SEEN_FRACTION
    twin_sure = (twin_confidence >= threshold).mean(axis=0) >= SEEN_FRACTION
    return [k for k in VISIBLE_CANDIDATES if sure[k] and twin_sure[k]]


def motion_features(xy: np.ndarray, joints: list[int]) -> tuple[np.ndarray, float]:
    """The chosen joints' motion, per frame (T, 2 J): positions less their mean over time, in
    shoulder widths (so recordings of another zoom compare) -> features, their largest
    per-joint spread over time (shoulder widths)."""
    p = xy[:, joints]
    width = np.nanmedian(np.linalg.norm(xy[:, 5] - xy[:, 6], axis=1))
    scale = width if np.isfinite(width) and width > 1e-6 else np.nanstd(p) or 1.0
    f = (p - np.nanmean(p, axis=0)) / scale
    spread = float(np.nanmax(np.nanstd(f, axis=0).sum(axis=1))) if len(joints) else 0.0
    return f.reshape(len(xy), -1), spread


def similarity(src: np.ndarray, dst: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """The 2x3 similarity (scale, rotation, translation) taking points src (N, 2) onto dst
    (N, 2) in least squares, weighted (Umeyama's closed form)."""
    w = weight / weight.sum()
    ms, md = w @ src, w @ dst
    s, d = src - ms, dst - md
    cov = (d * w[:, None]).T @ s
    u, sv, vt = np.linalg.svd(cov)
    flip = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
    r = u @ flip @ vt
    var = (w * (s**2).sum(axis=1)).sum()
    scale = float((sv * np.diag(flip)).sum() / var) if var > 0 else 1.0
    return np.hstack([scale * r, (md - scale * r @ ms)[:, None]])


def sample(xy: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Keypoints (T, J, D) at fractional frame indices (clipped to the recording): linear
    between the two frames around each."""
    index = np.clip(index, 0, len(xy) - 1)
    lo = np.floor(index).astype(int)
    hi = np.minimum(lo + 1, len(xy) - 1)
    t = (index - lo).reshape(-1, *([1] * (xy.ndim - 1)))
    return xy[lo] * (1 - t) + xy[hi] * t


@dataclass(frozen=True)
class Transfer:
    """The twin's keypoints on the recording's frames: xy (T, 17, 2), the twin's model
    confidence there (T, 17), how the two were aligned and on which joints."""

    xy: np.ndarray
    confidence: np.ndarray
    twin_frame: np.ndarray  # (T,) the twin's (fractional) frame matched to each frame
    method: str  # "dtw" or "tempo"
    joints: list[int]
    transform: np.ndarray  # 2x3, twin px -> recording px


def transfer(
    xy: np.ndarray,
    confidence: np.ndarray,
    twin_xy: np.ndarray,
    twin_confidence: np.ndarray,
    threshold: float,
    fps: float,
    twin_fps: float,
    tempo: tuple[Tempo, Tempo] | None = None,
    offset: float = 0.0,
) -> Transfer:
    """The twin (keypoints twin_xy (T2, 17, 2), confidence (T2, 17)) aligned to the recording
    (xy (T, 17, 2) after flow, confidence (T, 17)) and registered onto it. ``tempo``: both
    recordings' timing, used where the visible joints hardly move; ``offset``: twin frames
    added to the alignment. Raises TwinError (no file named: the caller adds it) when no
    joint is shown by both."""
    joints = shown_joints(confidence, twin_confidence, threshold)
    if len(joints) < MIN_JOINTS:
        raise TwinError(
            f"the recording and its twin show {len(joints)} of the head, shoulder and arm joints in common "
            f"(at least {MIN_JOINTS} needed to register them)"
        )
    feat, spread = motion_features(xy, joints)
    twin_feat, twin_spread = motion_features(twin_xy, joints)
    if min(spread, twin_spread) < MOTION_MIN and tempo is not None:
        index, method = tempo_index(len(xy), fps, tempo[0], twin_fps, tempo[1]), "tempo"
    else:
        index, method = path_to_index(dtw(feat, twin_feat), len(xy)), "dtw"
    index = np.clip(index + offset, 0, len(twin_xy) - 1)
    moved = sample(twin_xy, index)
    moved_conf = sample(twin_confidence, index)
    # The fit is on each joint's mean over the aligned frames (alignment errors of a frame
    # or two, which would tilt a per-frame fit, average out), a joint weighted less the more
    # it moves (its mean depends the more on the alignment).
    w = confidence[:, joints] * moved_conf[:, joints]
    w = np.where(np.isfinite(xy[:, joints]).all(axis=2) & np.isfinite(moved[:, joints]).all(axis=2), w, 0.0)
    total = w.sum(axis=0)
    good = total > 0
    if good.sum() < MIN_JOINTS:
        raise TwinError("no frame where the recording and its twin both show the joints they share")
    mean = lambda p: np.einsum("tj,tjd->jd", w, np.nan_to_num(p[:, joints])) / np.maximum(total, 1e-12)[:, None]
    spread = np.nanstd(xy[:, joints], axis=0).sum(axis=1)  # px
    m = similarity(mean(moved)[good], mean(xy)[good], (total / (spread**2 + STILL_PX**2))[good])
    registered = moved @ m[:, :2].T + m[:, 2]
    return Transfer(registered, moved_conf, index, method, joints, m)
