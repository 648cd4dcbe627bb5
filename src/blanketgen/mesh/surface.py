"""How far one body surface lies from another, for fitting anny's shape to a subject's SMPL
mesh. Plain numpy and scipy: the two meshes share no topology, so the
measure is the symmetric nearest-vertex distance (each model's vertices are 1-2 cm apart,
finer than the shape differences it has to tell apart).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def surface_distances(a: np.ndarray, b: np.ndarray, tree_b: cKDTree | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(distance of each vertex of ``a`` to the nearest of ``b``, and of each of ``b`` to the
    nearest of ``a``), metres. ``tree_b``: a prebuilt tree of ``b`` (it is the fixed target
    of a fit)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    to_b, _ = (tree_b or cKDTree(b)).query(a, k=1)
    to_a, _ = cKDTree(a).query(b, k=1)
    return to_b, to_a


def chamfer_m(a: np.ndarray, b: np.ndarray, tree_b: cKDTree | None = None) -> float:
    """Mean of the two directions' mean distances (m): 0 only when each surface's vertices lie
    on the other's."""
    to_b, to_a = surface_distances(a, b, tree_b)
    return 0.5 * (float(to_b.mean()) + float(to_a.mean()))
