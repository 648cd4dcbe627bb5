"""Render-time smoothing of the blanket grid: Catmull-Clark subdivision, as Blender's
Subdivision Surface modifier draws it (dissertation 4.5), for a regular (n+1) x (n+1) vertex grid.

On a regular quad grid Catmull-Clark is the tensor product of cubic B-spline curve
subdivision along the two grid directions; at the grid's border the curve rule runs along
the border and the border's end points (the corners) stay where they are, Blender's
"keep corners". Blender then places the vertices on the limit surface
(``use_limit_surface``, on by default): the tensor product of the curve limit mask
(1, 4, 1) / 6. Pure numpy; works on any trailing axes (positions, several frames).
"""

from __future__ import annotations

import math

import numpy as np


def _refine(p: np.ndarray, axis: int) -> np.ndarray:
    """One cubic B-spline subdivision step along ``axis`` (n+1 points -> 2n+1), end points kept."""
    p = np.moveaxis(p, axis, 0)
    n = p.shape[0] - 1
    out = np.empty((2 * n + 1,) + p.shape[1:], dtype=np.float64)
    out[1::2] = 0.5 * (p[:-1] + p[1:])  # edge points
    out[2:-1:2] = (p[:-2] + 6.0 * p[1:-1] + p[2:]) / 8.0  # vertex points
    out[0], out[-1] = p[0], p[-1]
    return np.moveaxis(out, 0, axis)


def _limit(p: np.ndarray, axis: int) -> np.ndarray:
    p = np.moveaxis(p, axis, 0)
    out = p.astype(np.float64, copy=True)
    out[1:-1] = (p[:-2] + 4.0 * p[1:-1] + p[2:]) / 6.0
    return np.moveaxis(out, 0, axis)


def subdivide_grid(vertices: np.ndarray, n: int, levels: int) -> np.ndarray:
    """(..., (n+1)^2, 3) grid vertices in mesh.grid's order -> (..., (m+1)^2, 3),
    m = n * 2**levels, on the limit surface (unchanged when ``levels`` is 0)."""
    v = np.asarray(vertices, dtype=np.float64)
    lead = v.shape[:-2]
    g = v.reshape(lead + (n + 1, n + 1, 3))
    if levels == 0:
        return v
    a, b = len(lead), len(lead) + 1
    for _ in range(levels):
        g = _refine(_refine(g, a), b)
    g = _limit(_limit(g, a), b)
    m = n * 2**levels
    return g.reshape(lead + ((m + 1) ** 2, 3))


def grid_triangles(n: int) -> np.ndarray:
    """(2 n^2, 3) triangles of an (n+1) x (n+1) grid, quads split as scene.placement does, each
    quad's two in turn (a rasteriser then finds shared vertices still in its vertex cache)."""
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return np.stack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=1).reshape(-1, 3).astype(np.int32)


def grid_size(vertex_count: int) -> int:
    """n for an (n+1)^2 vertex grid; an error for a count that is no square."""
    side = math.isqrt(vertex_count)
    if side * side != vertex_count or side < 2:
        raise ValueError(
            f"a blanket of {vertex_count} vertices is no square grid; the raster renderer subdivides grids only"
        )
    return side - 1
