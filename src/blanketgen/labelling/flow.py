"""Optical flow for annotation: keypoints carried from frame to frame by OpenCV's pyramidal
Lucas-Kanade, each step checked forward-backward (a point that does not come back to within
FB_MAX_PX of where it started has lost its texture and is dropped from then on).

Three uses: ``track`` carries points between two frames; ``propagate`` fills the frames
where the pose model is unsure from the confident ones on both sides (the prior);
``repropagate`` re-carries one joint from a person's correction to the neighbouring
keyframes (the correction page)."""

from __future__ import annotations

import cv2
import numpy as np

from blanketgen.labelling.recording import Recording
from blanketgen.labelling.store import PROPAGATE, AnnotationStore, Keypoint, Source

LK_WINDOW = 21  # px, the patch Lucas-Kanade matches at each pyramid level
LK_LEVELS = 3  # pyramid levels above the frame: motions up to ~2**3 x the window
LK_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
FB_MAX_PX = 1.0  # forward-backward error above which a step is not trusted
DECAY = 0.97  # a carried keypoint's confidence, per frame away from where it was known (halves in ~23)


def _lk(a: np.ndarray, b: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) of grey frame a, found in grey frame b -> (N, 2), ok (N,) by the
    forward-backward check and staying inside the frame."""
    p0 = np.ascontiguousarray(pts, np.float32).reshape(-1, 1, 2)
    win = (LK_WINDOW, LK_WINDOW)
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(a, b, p0, None, winSize=win, maxLevel=LK_LEVELS, criteria=LK_CRITERIA)  # type: ignore[call-overload]
    back, st2, _ = cv2.calcOpticalFlowPyrLK(b, a, p1, None, winSize=win, maxLevel=LK_LEVELS, criteria=LK_CRITERIA)  # type: ignore[call-overload]
    p1, back = np.asarray(p1).reshape(-1, 2), np.asarray(back).reshape(-1, 2)
    h, w = a.shape[:2]
    inside = (p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] <= h - 1)
    fb = np.linalg.norm(back - p0.reshape(-1, 2), axis=1)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb < FB_MAX_PX) & inside
    return p1.astype(np.float64), ok


def track(recording: Recording, start: int, xy: np.ndarray, stop: int) -> tuple[np.ndarray, np.ndarray]:
    """Points xy (J, 2) of frame ``start`` carried frame by frame to ``stop`` (either
    direction) -> xy (n, J, 2), ok (n, J), n = |stop - start| + 1, row 0 = start.

    A point is ok until its first failed step (or from the start, when NaN); after it, it
    stays where it was last found."""
    step = 1 if stop >= start else -1
    n = abs(stop - start) + 1
    cur = np.array(xy, np.float64).reshape(-1, 2)
    alive = np.isfinite(cur).all(axis=1)
    out = np.empty((n, len(cur), 2))
    ok = np.zeros((n, len(cur)), bool)
    out[0], ok[0] = cur, alive
    for k in range(1, n):
        f = start + step * k
        if alive.any():
            idx = np.flatnonzero(alive)
            moved, good = _lk(recording.gray(f - step), recording.gray(f), cur[idx])
            cur[idx[good]] = moved[good]
            alive[idx[~good]] = False
        out[k], ok[k] = cur, alive
    return out, ok


def _carry(recording: Recording, xy: np.ndarray, confidence: np.ndarray, anchor: np.ndarray, frames: range):
    """One direction of ``propagate``: walking ``frames``, each joint restarts from the model
    where it is an anchor and is carried by flow elsewhere, its confidence decaying -> xy, conf."""
    t, j = confidence.shape
    out = np.full((t, j, 2), np.nan)
    conf = np.zeros((t, j))
    cur = np.full((j, 2), np.nan)
    c = np.zeros(j)
    prev = None
    for f in frames:
        live = np.flatnonzero(c > 0)
        if prev is not None and len(live):
            moved, good = _lk(recording.gray(prev), recording.gray(f), cur[live])
            cur[live[good]] = moved[good]
            c[live[good]] *= DECAY
            c[live[~good]] = 0.0
        a = anchor[f]
        cur[a], c[a] = xy[f, a], confidence[f, a]
        out[f], conf[f] = cur, c
        prev = f
    return out, conf


def propagate(
    recording: Recording, xy: np.ndarray, confidence: np.ndarray, threshold: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pose model's keypoints xy (T, J, 2) with confidence (T, J): where a joint's
    confidence is below ``threshold``, flow carries it forward and backward from the nearest
    frames where it is at or above, the two directions weighted by their confidence (which
    decays per frame carried). -> xy, confidence, carried (T, J) bool: where flow replaced
    the model (flow more confident than the model there)."""
    anchor = (confidence >= threshold) & np.isfinite(xy).all(axis=2)
    t = len(confidence)
    fxy, fc = _carry(recording, xy, confidence, anchor, range(t))
    bxy, bc = _carry(recording, xy, confidence, anchor, range(t - 1, -1, -1))
    total = fc + bc
    with np.errstate(invalid="ignore", divide="ignore"):
        mixed = (np.nan_to_num(fxy) * fc[..., None] + np.nan_to_num(bxy) * bc[..., None]) / total[..., None]
    flow_conf = np.maximum(fc, bc)
    carried = ~anchor & (total > 0) & (flow_conf > np.where(np.isfinite(xy).all(axis=2), confidence, 0.0))
    out_xy = np.where(carried[..., None], mixed, xy)
    out_c = np.where(carried, flow_conf, confidence)
    return out_xy, out_c, carried


def _segment(
    recording: Recording, first: int, xy_first: np.ndarray, last: int, xy_last: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One joint over the frames strictly between keyframe ``first`` and ``last`` (``last``
    just past the recording's end, or before its start, when it has no keyframe there, then
    ``xy_last`` is None): carried from ``first``, and back from ``last`` when it is a
    keyframe, mixed by confidence -> frames, xy (n, 2), confidence (n,) (0 where lost)."""
    step = 1 if last > first else -1
    frames = np.arange(first + step, last, step)
    if not len(frames):
        return frames, np.empty((0, 2)), np.empty(0)
    a_xy, a_ok = track(recording, first, xy_first[None], int(frames[-1]))
    d = np.arange(1, len(frames) + 1)
    w_a = np.where(a_ok[1:, 0], DECAY**d, 0.0)
    xy, w = a_xy[1:, 0] * w_a[:, None], w_a.copy()
    if xy_last is not None:
        b_xy, b_ok = track(recording, last, xy_last[None], int(frames[0]))
        w_b = np.where(b_ok[1:, 0], DECAY ** np.arange(1, len(frames) + 1), 0.0)[::-1]
        xy, w = xy + b_xy[1:, 0][::-1] * w_b[:, None], np.maximum(w, w_b)
        total = w_a + w_b
    else:
        total = w_a
    with np.errstate(invalid="ignore", divide="ignore"):
        xy = xy / total[:, None]
    return frames, xy, np.where(total > 0, w, 0.0)


REPROPAGATE_SPAN = 150  # frames a correction re-carries each way at most: a drag answers in seconds


def repropagate(store: AnnotationStore, recording: Recording, frame: int, joint: int) -> int:
    """After a person placed (frame, joint) by hand: flow re-carries that joint forward and
    backward from it up to (not including) the next and previous keyframes of the joint, or
    REPROPAGATE_SPAN frames, mixed with the flow back from those keyframes, and writes the carried keypoints
    (source flow, confidence falling with the distance from a keyframe; each frame keeps
    its hidden flag; a frame flow lost in both directions keeps what it had) as one edit.
    -> the number of keypoints written."""
    k = store.keypoint(frame, joint)
    if k is None or k.source != Source.MANUAL:
        raise ValueError(f"{store.path}: frame {frame} joint {joint} is not a keyframe")
    keys = store.keyframes(joint)
    before = [f for f in keys if f < frame]
    after = [f for f in keys if f > frame]
    here = np.array([k.x, k.y])
    changes: list[Keypoint] = []
    ends = (
        min(after[0] if after else len(recording), frame + REPROPAGATE_SPAN + 1),
        max(before[-1] if before else -1, frame - REPROPAGATE_SPAN - 1),
    )
    for last in ends:
        other = store.keypoint(last, joint) if last in keys else None  # flow back only from a keyframe
        xy_last = np.array([other.x, other.y]) if other is not None else None
        frames, xy, conf = _segment(recording, frame, here, last, xy_last)
        for f, p, c in zip(frames, xy, conf, strict=True):
            if c <= 0:
                continue
            old = store.keypoint(int(f), joint)
            hidden = old.hidden if old is not None else k.hidden
            changes.append(Keypoint(int(f), joint, float(p[0]), float(p[1]), float(c), Source.FLOW, hidden))
    if changes:
        store.edit(changes, kind=PROPAGATE)
    return len(changes)
