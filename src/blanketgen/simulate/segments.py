"""Which original frames each generated video covers (seed 4.4, with its bug fixed).

The seed restarts after a failed simulation at max(end, start + 48) so a blanket that
falls off during settling cannot stall the pipeline. Its implementation always used
start + 48, so videos overlapped; here the rule is applied as written, and a segment is
the half-open range [start, end) of original frames, so segments never share a frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Segment:
    """Original frames [start, end) of one generated video, and why it ended."""

    start: int
    end: int
    reason: str

    @property
    def num_frames(self) -> int:
        return self.end - self.start


def next_start(start: int, end: int, min_stride: int) -> int:
    """The seed's restart rule, max(end, start + stride)."""
    return max(end, start + min_stride)


def nearest_distance(blanket: np.ndarray, body: np.ndarray) -> float:
    """Distance from the blanket's nearest vertex to the body's nearest vertex (m)."""
    d, _ = cKDTree(np.asarray(body, dtype=np.float64)).query(np.asarray(blanket, dtype=np.float64), k=1)
    return float(d.min())


def fell_off(blanket: np.ndarray, body: np.ndarray, threshold_m: float) -> bool:
    """The blanket's nearest vertex is farther than threshold_m from the body (seed 4.4)."""
    return nearest_distance(blanket, body) > threshold_m


def segments_overlap(segments: list[Segment]) -> bool:
    frames = np.concatenate([np.arange(s.start, s.end) for s in segments]) if segments else np.array([])
    return len(frames) != len(np.unique(frames))
