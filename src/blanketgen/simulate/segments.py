"""Which original frames each generated video covers (seed 4.4, with its bug fixed).

The seed restarts after a failed simulation at max(end, start + 48) so a blanket that
falls off during settling cannot stall the pipeline. Its implementation always used
start + 48, so videos overlapped; here the rule is applied as written, and a segment is
the half-open range [start, end) of original frames, so segments never share a frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# Reasons that are no failure of the cloth but of the view: the next segment starts where
# this one ended, with a bed placed for the new view, rather than a stride later (the
# stride keeps a blanket from being dropped again and again onto the motion that just threw
# it off). A camera that passes close to a standing person sees the bed placed for its
# first view edge on, and the blanket covers too little of the person: the next bed faces
# the camera again (issue 11, item 7: on the circling scene the stride lost the second
# person's last 25 of 40 frames).
RESTART_AT_END: tuple[str, ...] = ("view_turned", "blanket_not_over_subject")
# The rule of output folders begun before blanket_not_over_subject restarted at the end: a
# folder keeps the rule it was begun with (runner.manifest), so its videos never overlap.
LEGACY_RESTART_AT_END: tuple[str, ...] = ("view_turned",)


def next_start(start: int, end: int, min_stride: int, reason: str = "",
               restart_at_end: tuple[str, ...] = RESTART_AT_END) -> int:
    """The seed's restart rule, max(end, start + stride); at ``end`` itself when the segment
    ended for a reason in ``restart_at_end`` after at least one frame."""
    if reason in restart_at_end and end > start:
        return end
    return max(end, start + min_stride)


def nearest_distance(blanket: np.ndarray, body: np.ndarray) -> float:
    """Distance from the blanket's nearest vertex to the body's nearest vertex (m)."""
    d, _ = cKDTree(np.asarray(body, dtype=np.float64)).query(np.asarray(blanket, dtype=np.float64), k=1)
    return float(d.min())


def fell_off(blanket: np.ndarray, body: np.ndarray, threshold_m: float) -> bool:
    """The blanket's nearest vertex is farther than threshold_m from the body (seed 4.4)."""
    return nearest_distance(blanket, body) > threshold_m

