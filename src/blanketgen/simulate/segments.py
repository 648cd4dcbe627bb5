"""Which original frames each generated video covers (dissertation 4.4, its rule as written).

The dissertation restarts after a failed simulation at max(end, start + 48) so a blanket
that falls off during settling cannot stall the pipeline. Its implementation always used
start + 48, so videos overlapped; here the rule is applied as written, and a segment is
the half-open range [start, end) of original frames, so segments never share a frame.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
from scipy.spatial import cKDTree


class EndReason(StrEnum):
    """Why a segment (or one covered subject's blanket in it) ended; the values are what
    segments.json and report.json write."""

    VIEW_TURNED = "view_turned"  # the camera went round the bed placed for the first view
    CLOTH_NAN = "cloth_nan"
    BLANKET_FELL_OFF = "blanket_fell_off"
    CLOTH_OVERSTRETCHED = "cloth_overstretched"
    BLANKET_INSIDE_BODY_OR_BED = "blanket_inside_body_or_bed"
    BLANKET_NOT_OVER_SUBJECT = "blanket_not_over_subject"
    END_OF_VALID_FRAMES = "end_of_valid_frames"  # the subject's usable run of frames ended
    ANOTHER_SUBJECT_ENDED = "another_subject_ended"  # --cover all: the segment ended for another's reason


# Reasons after which the next segment starts where this one ended, with a bed placed for
# the new view, rather than a stride later (the stride keeps a blanket from being dropped
# again and again onto the motion that just threw it off). ``view_turned`` is no failure of
# the cloth: the camera went round the bed placed for the first view. A coverage cut may be
# the view too (a camera passing close to a person sees that bed edge on) or the motion
# carrying the blanket off (the brisk walk's, where a fresh blanket keeps the frames the
# stride would lose; docs/validation.md, newton's steps). A fresh blanket
# helps either way, but one that keeps slipping off must not restart on every frame: so
# after a coverage cut the next segment starts at the cut only when this one kept at least
# as many frames as a restart simulates to settle (RESTART_AFTER_SETTLE); a blanket that
# keeps slipping off then costs at most twice the cloth of the frames it keeps, not a
# settle for every one-frame video.
RESTART_AT_END: tuple[EndReason, ...] = (EndReason.VIEW_TURNED, EndReason.BLANKET_NOT_OVER_SUBJECT)
RESTART_AFTER_SETTLE: tuple[EndReason, ...] = (EndReason.BLANKET_NOT_OVER_SUBJECT,)


def next_start(start: int, end: int, min_stride: int, reason: EndReason | None = None, settle_frames: int = 0) -> int:
    """The dissertation's restart rule, max(end, start + stride); at ``end`` itself when the segment
    ended for a reason in RESTART_AT_END after at least one frame (after at least
    ``settle_frames`` for a reason in RESTART_AFTER_SETTLE; the runner passes
    schedule.settle_frames, and 0 leaves that bound out)."""
    kept = end - start
    if reason in RESTART_AT_END and kept > 0 and (reason not in RESTART_AFTER_SETTLE or kept >= settle_frames):
        return end
    return max(end, start + min_stride)


def nearest_distance(blanket: np.ndarray, body: np.ndarray) -> float:
    """Distance from the blanket's nearest vertex to the body's nearest vertex (m)."""
    d, _ = cKDTree(np.asarray(body, dtype=np.float64)).query(np.asarray(blanket, dtype=np.float64), k=1)
    return float(d.min())


def fell_off(blanket: np.ndarray, body: np.ndarray, threshold_m: float) -> bool:
    """The blanket's nearest vertex is farther than threshold_m from the body (dissertation 4.4)."""
    return nearest_distance(blanket, body) > threshold_m
