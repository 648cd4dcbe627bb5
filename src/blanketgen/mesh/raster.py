"""A small z-buffer rasteriser for label masks: which person owns each pixel, and how deep.

Cycles renders the blanket over holdout bodies, so its alpha says where the blanket is but
not whose body is behind it. The masks need that, exactly and per subject, so each body
mesh is rasterised here (numpy, vectorised over triangles and their covered pixels) with
the same pinhole model and pixel-centre convention as ``camera.project``: pixel (x, y)
is sampled at its centre, the point (x, y) in projected coordinates.
"""

from __future__ import annotations

import numpy as np

from blanketgen.camera import Intrinsics, project

_NEAR = 1e-3  # metres; faces with a vertex nearer than this (or behind the camera) are dropped
_CHUNK = 4_000_000  # candidate pixels per batch, bounds memory at full HD


def rasterize_depth(vertices_cam: np.ndarray, faces: np.ndarray, K: Intrinsics) -> np.ndarray:
    """(V, 3) camera-frame vertices, (F, 3) faces -> (H, W) float32 camera depth of the
    nearest surface, inf where the mesh does not cover the pixel centre.

    Depth is interpolated perspective-correctly (1/z linear in the image). Both windings
    are filled: silhouettes do not depend on face orientation.
    """
    v = np.asarray(vertices_cam, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    depth = np.full(K.height * K.width, np.inf, dtype=np.float64)
    z = v[f, 2]  # (F, 3)
    f = f[(z > _NEAR).all(axis=1)]
    if len(f) == 0:
        return depth.reshape(K.height, K.width).astype(np.float32)
    uv = project(v, K)
    p = uv[f]  # (F, 3, 2)
    iz = 1.0 / v[f, 2]  # (F, 3)
    x0 = np.clip(np.ceil(p[..., 0].min(1)), 0, K.width).astype(np.int64)
    x1 = np.clip(np.floor(p[..., 0].max(1)), -1, K.width - 1).astype(np.int64)
    y0 = np.clip(np.ceil(p[..., 1].min(1)), 0, K.height).astype(np.int64)
    y1 = np.clip(np.floor(p[..., 1].max(1)), -1, K.height - 1).astype(np.int64)
    w = np.maximum(x1 - x0 + 1, 0)
    n = w * np.maximum(y1 - y0 + 1, 0)
    keep = n > 0
    p, iz, x0, y0, w, n = p[keep], iz[keep], x0[keep], y0[keep], w[keep], n[keep]
    # Signed double area; degenerate (edge-on) faces cover no pixel centre.
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    ok = np.abs(area) > 1e-12
    p, iz, x0, y0, w, n, area = p[ok], iz[ok], x0[ok], y0[ok], w[ok], n[ok], area[ok]

    ends = np.cumsum(n)
    starts = ends - n
    lo = 0
    while lo < len(n):
        hi = max(int(np.searchsorted(ends, starts[lo] + _CHUNK, side="right")), lo + 1)
        _fill(depth, K.width, p[lo:hi], iz[lo:hi], x0[lo:hi], y0[lo:hi], w[lo:hi], n[lo:hi], area[lo:hi])
        lo = hi
    return depth.reshape(K.height, K.width).astype(np.float32)


def _fill(depth, width, p, iz, x0, y0, w, n, area) -> None:
    tri = np.repeat(np.arange(len(n)), n)
    off = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    x = x0[tri] + off % w[tri]
    y = y0[tri] + off // w[tri]
    P = p[tri]

    # Barycentric weights from edge functions, normalised by the signed area.
    def edge(i: int, j: int) -> np.ndarray:
        return (P[:, j, 0] - P[:, i, 0]) * (y - P[:, i, 1]) - (P[:, j, 1] - P[:, i, 1]) * (x - P[:, i, 0])

    A = area[tri]
    l0, l1, l2 = edge(1, 2) / A, edge(2, 0) / A, edge(0, 1) / A
    inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
    I = iz[tri[inside]]
    zi = 1.0 / (l0[inside] * I[:, 0] + l1[inside] * I[:, 1] + l2[inside] * I[:, 2])
    np.minimum.at(depth, y[inside] * width + x[inside], zi)


def owner_map(depths: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per-subject depth maps -> (owner (H, W) int, -1 where no body; depth (H, W))."""
    if not depths:
        raise ValueError("owner_map needs at least one depth map")
    # One map at a time, not an argmin over their stack, which is slow at full resolution
    # (docs/validation.md). Ties go to the first subject, as argmin's would.
    nearest = np.array(depths[0], dtype=np.result_type(*depths))
    owner = np.zeros(nearest.shape, dtype=np.intp)
    for q, d in enumerate(depths[1:], start=1):
        closer = d < nearest
        owner[closer] = q
        np.copyto(nearest, d, where=closer)
    owner[~np.isfinite(nearest)] = -1
    return owner, nearest
