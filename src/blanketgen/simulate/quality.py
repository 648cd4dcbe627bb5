"""Geometric checks on a simulated blanket: does it lie on the body, never inside it?"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (V, 3) of a triangle mesh."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def signed_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, k: int = 8) -> np.ndarray:
    """Approximate signed distance of points to a closed mesh (negative inside).

    Magnitude: distance to the nearest of the mesh's triangles among those around the k
    nearest vertices; sign: which side of that triangle's plane the point lies on. Exact
    for points near a smooth surface, which is where the blanket is.
    """
    p = np.asarray(points, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    # Triangles incident to each vertex, padded.
    order = np.argsort(f.ravel(), kind="stable")
    vert_of = f.ravel()[order]
    tri_of = order // 3
    starts = np.searchsorted(vert_of, np.arange(len(v)))
    ends = np.searchsorted(vert_of, np.arange(len(v)), side="right")
    max_deg = int((ends - starts).max())
    inc = np.full((len(v), max_deg), -1)
    for d in range(max_deg):
        has = starts + d < ends
        inc[has, d] = tri_of[starts[has] + d]

    _, nearest = cKDTree(v).query(p, k=k)
    cand = inc[nearest].reshape(len(p), -1)  # (P, k*deg)
    best = np.full(len(p), np.inf)
    sign = np.ones(len(p))
    for c in range(cand.shape[1]):
        t = cand[:, c]
        ok = t >= 0
        if not ok.any():
            continue
        idx = np.where(ok)[0]
        tri = f[t[idx]]
        d, s = _point_triangle(p[idx], v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]])
        better = d < best[idx] - 1e-12
        best[idx[better]] = d[better]
        sign[idx[better]] = s[better]
    return best * sign


def _point_triangle(p, a, b, c):
    """Distance from points to triangles (row-wise) and the side of the triangle plane."""
    ab, ac, ap = b - a, c - a, p - a
    n = np.cross(ab, ac)
    nn = np.linalg.norm(n, axis=1)
    n_unit = n / np.maximum(nn, 1e-18)[:, None]
    # Barycentric projection, clamped by falling back to the edges.
    d00 = (ab * ab).sum(1); d01 = (ab * ac).sum(1); d11 = (ac * ac).sum(1)
    d20 = (ap * ab).sum(1); d21 = (ap * ac).sum(1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-18)
    vb = (d11 * d20 - d01 * d21) / den
    wb = (d00 * d21 - d01 * d20) / den
    inside = (vb >= 0) & (wb >= 0) & (vb + wb <= 1)
    plane = np.abs((ap * n_unit).sum(1))
    edge = np.minimum.reduce([_seg(p, a, b), _seg(p, b, c), _seg(p, c, a)])
    dist = np.where(inside, plane, edge)
    side = np.where((ap * n_unit).sum(1) >= 0, 1.0, -1.0)
    return dist, side


def _seg(p, a, b):
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def penetration_depth(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> float:
    """How far the deepest point sits inside the mesh (0 when none is inside), metres."""
    sd = signed_distance(points, vertices, faces)
    return float(max(0.0, -sd.min()))


def bed_penetration(points: np.ndarray, normal: np.ndarray, bed_top: float) -> float:
    """How far the deepest point sits past the bed's top face (0 when none does)."""
    return float(max(0.0, (np.asarray(points) @ normal - bed_top).max()))


def stretch_ratio(vertices: np.ndarray, rest: np.ndarray, quads: np.ndarray) -> float:
    """Largest edge length over its rest length, over the blanket's grid edges."""
    q = np.asarray(quads)
    e = np.concatenate([q[:, [0, 1]], q[:, [1, 2]]])
    cur = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    ref = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    return float((cur / np.maximum(ref, 1e-12)).max())
