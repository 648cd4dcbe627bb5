"""Contact as the cloth solver left it, measured before quality control moves anything.

Per simulated frame and per collider (every person, the bed): which blanket vertices it
encloses (``mesh.inside``: winding numbers, not the closest-point sign that resolves
contact) and how deep (their distance to its surface). A segment keeps a histogram of
those depths per collider (0.1 mm bins, sparse), so a sequence's percentiles add up
exactly from its segments'.
"""

from __future__ import annotations

import numpy as np

from blanketgen.mesh.closest import closest_points
from blanketgen.mesh.inside import inside
from blanketgen.simulate.quality import box_local, inside_box

BIN_MM = 0.1


def mesh_depths(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Depths (m) of the points a closed mesh encloses."""
    ins = inside(points, vertices, faces)
    if not ins.any():
        return np.zeros(0)
    return np.abs(closest_points(np.asarray(points)[ins], vertices, faces)[0])


def box_depths(
    points: np.ndarray, origin: np.ndarray, axes: np.ndarray, size: tuple[float, float], thickness: float
) -> np.ndarray:
    """Depths (m) of the points inside the bed's cuboid: the distance to its nearest face."""
    _, faces = box_local(points, origin, axes, size, thickness)
    ins = inside_box(points, origin, axes, size, thickness, margin=0.0)
    return faces[ins].min(axis=1)


class ContactTally:
    """Depth histograms per collider over a segment's kept frames."""

    def __init__(self) -> None:
        self.bins: dict[str, dict[int, int]] = {}
        self.max_mm: dict[str, float] = {}

    def add(self, name: str, depths_m: np.ndarray) -> None:
        hist = self.bins.setdefault(name, {})
        self.max_mm.setdefault(name, 0.0)
        if not len(depths_m):
            return
        mm = 1000.0 * np.asarray(depths_m)
        for b, n in zip(*np.unique(np.floor(mm / BIN_MM).astype(int), return_counts=True), strict=True):
            hist[int(b)] = hist.get(int(b), 0) + int(n)
        self.max_mm[name] = max(self.max_mm[name], round(float(mm.max()), 2))

    def summary(self) -> dict[str, dict]:
        return {name: summarize(self.bins[name], self.max_mm[name]) for name in self.bins}


def summarize(hist: dict[int, int], max_mm: float) -> dict:
    """{vertex_frames, p50_mm, p95_mm, max_mm, histogram}: percentiles at bin resolution
    (the bin's upper edge), the maximum exact."""
    n = sum(hist.values())
    out: dict = {
        "vertex_frames": n,
        "p50_mm": None,
        "p95_mm": None,
        "max_mm": round(max_mm, 2) if n else None,
        "histogram_0.1mm": {str(k): hist[k] for k in sorted(hist)},
    }
    if n:
        keys = sorted(hist)
        cum = np.cumsum([hist[k] for k in keys])
        for q, key in ((0.5, "p50_mm"), (0.95, "p95_mm")):
            b = keys[int(np.searchsorted(cum, q * n))]
            out[key] = round(min((b + 1) * BIN_MM, max_mm), 2)
    return out


def merge(summaries: list[dict[str, dict]]) -> dict[str, dict]:
    """Per collider, the summary of several segments' histograms together."""
    hists: dict[str, dict[int, int]] = {}
    maxima: dict[str, float] = {}
    for s in summaries:
        for name, d in s.items():
            h = hists.setdefault(name, {})
            for k, n in d["histogram_0.1mm"].items():
                h[int(k)] = h.get(int(k), 0) + n
            maxima[name] = max(maxima.get(name, 0.0), d["max_mm"] or 0.0)
    return {name: summarize(hists[name], maxima[name]) for name in sorted(hists)}
