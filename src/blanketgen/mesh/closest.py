"""Closest points on a closed triangle mesh, with the pseudonormal of the feature each lies
on: signed distances that are exact on a closed manifold mesh."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-18)


def _pseudonormals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face normals (F, 3), edge pseudonormals per triangle edge (F, 3, 3) for edges
    (0-1, 1-2, 2-0), and angle-weighted vertex pseudonormals (V, 3).

    Bærentzen and Aanæs: on a closed manifold mesh, the sign of (p - c) . n, with c the
    closest point and n the pseudonormal of the feature c lies on (face, edge or vertex),
    is exactly inside/outside. A face normal alone gets it wrong when c is on an edge
    or a vertex, as happens between fingers and toes.
    """
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    fn = _unit(np.cross(b - a, c - a))
    edges = np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1)  # (F, 3, 2)
    key = np.sort(edges, axis=-1).reshape(-1, 2).astype(np.int64)  # int32 faces would overflow below
    # One integer per undirected edge, ordered as its (low, high) row: np.unique in 1-D.
    _, inverse = np.unique(key[:, 0] * len(v) + key[:, 1], return_inverse=True)
    esum = np.zeros((inverse.max() + 1, 3))
    np.add.at(esum, inverse.ravel(), np.repeat(fn, 3, axis=0))
    en = _unit(esum)[inverse.ravel()].reshape(len(f), 3, 3)
    vn = np.zeros_like(v)
    corners = (a, b, c)
    for k in range(3):
        p0, p1, p2 = corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]
        cos = (_unit(p1 - p0) * _unit(p2 - p0)).sum(1)
        np.add.at(vn, f[:, k], fn * np.arccos(np.clip(cos, -1.0, 1.0))[:, None])
    return fn, en, _unit(vn)


def _incident_triangles(f: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V, max degree) triangle indices around each vertex, padded with -1."""
    order = np.argsort(f.ravel(), kind="stable")
    vert_of = f.ravel()[order]
    tri_of = order // 3
    starts = np.searchsorted(vert_of, np.arange(n_vertices))
    ends = np.searchsorted(vert_of, np.arange(n_vertices), side="right")
    inc = np.full((n_vertices, int((ends - starts).max())), -1)
    for d in range(inc.shape[1]):
        has = starts + d < ends
        inc[has, d] = tri_of[starts[has] + d]
    return inc


def closest_points(
    points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, k: int = 8
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance (P,), closest surface point (P, 3) and its pseudonormal (P, 3).

    The closest point is searched among the triangles around the k nearest vertices
    (exact for points closer to the surface than the local feature size, which is where
    a draped blanket is); the sign comes from that feature's pseudonormal, exact on a
    closed manifold mesh such as anny's skin or SMPL's.
    """
    p = np.asarray(points, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    fn, en, vn = _pseudonormals(v, f)
    inc = _incident_triangles(f, len(v))
    used = np.unique(f)  # vertices in no face have no triangle to offer
    _, nearest = cKDTree(v[used]).query(p, k=min(k, len(used)))
    cand = inc[used[nearest.reshape(len(p), -1)]].reshape(len(p), -1)
    # Neighbouring vertices share triangles: test each once, where it first appears (a
    # repeat can never be strictly closer than itself).
    order = np.argsort(cand, axis=1, kind="stable")
    ranked = np.take_along_axis(cand, order, axis=1)
    repeat = np.zeros_like(cand, dtype=bool)
    repeat[:, 1:] = ranked[:, 1:] == ranked[:, :-1]
    np.put_along_axis(cand, order, np.where(repeat, -1, ranked), axis=1)
    best = np.full(len(p), np.inf)
    best_point = np.zeros_like(p)
    best_normal = np.zeros_like(p)
    for col in range(cand.shape[1]):
        t = cand[:, col]
        idx = np.where(t >= 0)[0]
        if not len(idx):
            continue
        tri = f[t[idx]]
        closest, normal = _closest_on_triangle(
            p[idx], v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]], fn[t[idx]], en[t[idx]], vn[tri]
        )
        d = np.linalg.norm(p[idx] - closest, axis=1)
        better = d < best[idx] - 1e-12
        sel = idx[better]
        best[sel], best_point[sel], best_normal[sel] = d[better], closest[better], normal[better]
    sign = np.where(((p - best_point) * best_normal).sum(1) >= 0, 1.0, -1.0)
    return best * sign, best_point, best_normal


def signed_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, k: int = 8) -> np.ndarray:
    """Signed distance of points to a closed triangle mesh, metres, negative inside."""
    return closest_points(points, vertices, faces, k)[0]


def _closest_on_triangle(p, a, b, c, face_n, edge_n, vert_n):
    """Closest point on each triangle (row-wise) and the pseudonormal of its feature.

    edge_n (P, 3, 3) for edges ab, bc, ca; vert_n (P, 3, 3) for a, b, c.
    """
    ab, ac, ap = b - a, c - a, p - a
    d00 = (ab * ab).sum(1)
    d01 = (ab * ac).sum(1)
    d11 = (ac * ac).sum(1)
    d20 = (ap * ab).sum(1)
    d21 = (ap * ac).sum(1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-30)
    vb = (d11 * d20 - d01 * d21) / den
    wb = (d00 * d21 - d01 * d20) / den
    inside = (vb >= 0) & (wb >= 0) & (vb + wb <= 1)
    closest = a + vb[:, None] * ab + wb[:, None] * ac
    normal = face_n.copy()
    # Outside the face: the nearest of the three edges (segments), or one of their ends.
    seg_best = np.full(len(p), np.inf)
    seg_point = np.zeros_like(p)
    seg_normal = np.zeros_like(p)
    ends = ((a, b, 0, 1), (b, c, 1, 2), (c, a, 2, 0))
    for e, (s0, s1, i0, i1) in enumerate(ends):
        d = s1 - s0
        t = np.clip(((p - s0) * d).sum(1) / np.maximum((d * d).sum(1), 1e-30), 0.0, 1.0)
        q = s0 + t[:, None] * d
        dist = np.linalg.norm(p - q, axis=1)
        n = np.where((t <= 0)[:, None], vert_n[:, i0], np.where((t >= 1)[:, None], vert_n[:, i1], edge_n[:, e]))
        better = dist < seg_best
        seg_best[better], seg_point[better], seg_normal[better] = dist[better], q[better], n[better]
    closest[~inside] = seg_point[~inside]
    normal[~inside] = seg_normal[~inside]
    return closest, normal
