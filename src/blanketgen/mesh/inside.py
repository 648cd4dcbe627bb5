"""An independent inside test: the winding number of a closed, oriented mesh.

Quality control resolves contact with closest points and pseudonormals
(``mesh.closest``). That sign is wrong where a posed body intersects itself (a calf
pressed into the thigh of a bent knee, a hand against the hip): a point inside the thigh
whose closest surface is the calf's reads as outside. So penetration is *counted* here,
by another method, and QC and the tests count with it.

The winding number is the number of times the surface wraps around a point: 1 inside
(2 where two parts overlap), 0 outside, whatever the self-intersections. For a closed
oriented mesh it equals the signed count of surface crossings along any ray from the
point (+1 where the ray leaves through a face, -1 where it enters), which is what
``winding_number`` computes, for points off the surface whose ray misses every edge and
corner (all but a set of measure zero), along the mesh's thinnest axis (x, y or z: a lying
body is crossed front to back) with the triangles binned by their extent across it.
``solid_angle_winding_number`` is the textbook definition (the solid angle every triangle
subtends, summed; Jacobson et al. 2013), O(points x triangles), kept as the reference the
fast one is tested against.
"""

from __future__ import annotations

import numpy as np

_CHUNK = 2_000_000  # point-triangle pairs per batch


def winding_number(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, cell: float = 0.02) -> np.ndarray:
    """(P, 3) points, closed mesh (V, 3) / (F, 3) -> (P,) integer winding numbers (1 inside
    an outward-oriented mesh, 0 outside; negative for an inward-oriented one).

    Signed crossings of the ray from each point along +a, a the axis the mesh is thinnest
    along (a person lying down crossed front to back, not head to toe). The coordinates
    are rotated cyclically to put a last, which keeps them exact and the orientation as
    it was. Triangles are binned on a grid of ``cell`` metres across a, so each point
    meets only the few in its column, and of those only the ones reaching past it.
    """
    v = np.asarray(vertices, dtype=np.float64)
    out = np.zeros(len(np.asarray(points).reshape(-1, 3)), dtype=np.int64)
    if not len(out) or not len(faces):
        return out
    a = int(np.argmin(np.ptp(v, axis=0)))
    order = [(a + 1) % 3, (a + 2) % 3, a]
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)[:, order]
    v = v[:, order]
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]  # (F, 3, 3)
    origin = v[:, :2].min(axis=0)
    lo = np.floor((tri[:, :, :2].min(axis=1) - origin) / cell).astype(np.int64)
    hi = np.floor((tri[:, :, :2].max(axis=1) - origin) / cell).astype(np.int64)
    width = int(hi[:, 0].max()) + 1
    # (cell, triangle) pairs for every cell a triangle's box touches.
    span = hi - lo + 1
    counts = span[:, 0] * span[:, 1]
    t_idx = np.repeat(np.arange(len(f)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    cx = lo[t_idx, 0] + k % span[t_idx, 0]
    cy = lo[t_idx, 1] + k // span[t_idx, 0]
    cells = cy * width + cx
    order_c = np.argsort(cells, kind="stable")
    cells, t_idx = cells[order_c], t_idx[order_c]
    pc = np.floor((p[:, :2] - origin) / cell).astype(np.int64)
    inside_grid = (pc >= 0).all(axis=1) & (pc[:, 0] < width) & (pc[:, 1] <= hi[:, 1].max())
    pcell = np.where(inside_grid, pc[:, 1] * width + pc[:, 0], -1)
    start = np.searchsorted(cells, pcell, side="left")
    stop = np.searchsorted(cells, pcell, side="right")
    n_pairs = np.where(inside_grid, stop - start, 0)
    if n_pairs.sum() == 0:
        return out
    pi = np.repeat(np.arange(len(p)), n_pairs)
    j = np.arange(n_pairs.sum()) - np.repeat(np.cumsum(n_pairs) - n_pairs, n_pairs)
    ti = t_idx[np.repeat(start, n_pairs) + j]
    ahead = tri[ti, :, 2].max(axis=1) > p[pi, 2]  # a crossing past the point needs a corner past it
    pi, ti = pi[ahead], ti[ahead]
    a0, b0, c0 = tri[ti, 0], tri[ti, 1], tri[ti, 2]
    q = p[pi]
    # Point strictly inside the triangle's projection (edge functions): a ray exactly through an
    # edge or a corner, or a point exactly on a face across it, is measure zero on a posed body.
    e0 = _edge(a0, b0, q)
    e1 = _edge(b0, c0, q)
    e2 = _edge(c0, a0, q)
    area = _edge(a0, b0, c0)
    pos = (e0 > 0) & (e1 > 0) & (e2 > 0)
    neg = (e0 < 0) & (e1 < 0) & (e2 < 0)
    hit = (pos | neg) & (area != 0)
    # Height of the crossing: barycentric interpolation along the ray's axis.
    with np.errstate(invalid="ignore", divide="ignore"):
        z = (e1 * a0[:, 2] + e2 * b0[:, 2] + e0 * c0[:, 2]) / area
    hit &= z > q[:, 2]
    sign = np.where(area > 0, 1, -1)  # the face's normal points along the ray (leaving) or against it
    np.add.at(out, pi[hit], sign[hit])
    return out


def _edge(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Twice the signed area of (a, b, q) in the xy plane."""
    return (b[:, 0] - a[:, 0]) * (q[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (q[:, 0] - a[:, 0])


def solid_angle_winding_number(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(P,) generalized winding numbers by solid angles (the reference; slow)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]  # (F, 3, 3)
    out = np.zeros(len(p))
    step = max(1, _CHUNK // max(1, len(tri)))
    for s in range(0, len(p), step):
        r = tri[None] - p[s : s + step, None, None]  # (B, F, 3, 3) corners relative to the point
        a, b, c = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("bfi,bfi->bf", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("bfi,bfi->bf", a, b) * lc
            + np.einsum("bfi,bfi->bf", b, c) * la
            + np.einsum("bfi,bfi->bf", c, a) * lb
        )
        out[s : s + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


def inside(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, within_m: float | None = None) -> np.ndarray:
    """(P,) bool: the points a closed mesh encloses (winding number not 0), either orientation.

    With ``within_m``, only points within that distance of a mesh vertex are tested, the
    others count as outside: for the ~90k points a frame of the render-time surface, where a
    winding number for every point would cost seconds. A point that far from every vertex
    and still inside lies deep in the body, where the blanket's control vertices around it,
    checked without this limit, would be too.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(vertices, dtype=np.float64)
    pad = 0.0 if within_m is None else within_m
    cand = np.where(((p >= v.min(axis=0) - pad) & (p <= v.max(axis=0) + pad)).all(axis=1))[0]
    if within_m is not None and len(cand):
        from scipy.spatial import cKDTree

        cand = cand[cKDTree(v).query(p[cand], distance_upper_bound=within_m)[0] < within_m]
    out = np.zeros(len(p), dtype=bool)
    if len(cand):
        out[cand] = winding_number(p[cand], v, faces) != 0
    return out


def distance_to_mesh(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(P,) exact distance from each point to the nearest triangle, by brute force over
    every triangle: the reference the depths QC records (closest points near the k nearest
    vertices, mesh.closest) are checked against. O(points x triangles)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    out = np.full(len(p), np.inf)
    step = max(1, _CHUNK // max(1, len(tri)))
    for s in range(0, len(p), step):
        q = p[s : s + step, None]  # (B, 1, 3)
        a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
        out[s : s + step] = np.sqrt(_sq_dist_triangles(q, a, b, c).min(axis=1))
    return out


def _sq_dist_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Squared distances (B, F): the minimum over the triangle's interior (when the point's
    projection falls inside) and its three edges."""
    ab, ac = b - a, c - a
    n = np.cross(ab, ac)
    nn = np.maximum(np.einsum("...i,...i->...", n, n), 1e-30)
    ap = p - a
    d = np.einsum("...i,...i->...", ap, n) / nn  # signed height over the plane, in units of |n|
    proj = p - d[..., None] * n
    # Barycentric test of the projection.
    v2 = proj - a
    d00, d01, d11 = (np.einsum("...i,...i->...", x, y) for x, y in ((ab, ab), (ab, ac), (ac, ac)))
    d20, d21 = np.einsum("...i,...i->...", v2, ab), np.einsum("...i,...i->...", v2, ac)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-30)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    face = (v >= 0) & (w >= 0) & (v + w <= 1)
    best = np.where(face, d * d * nn, np.inf)
    for e0, e1 in ((a, b), (b, c), (c, a)):
        e = e1 - e0
        t = np.clip(
            np.einsum("...i,...i->...", p - e0, e) / np.maximum(np.einsum("...i,...i->...", e, e), 1e-30), 0.0, 1.0
        )
        diff = p - (e0 + t[..., None] * e)
        best = np.minimum(best, np.einsum("...i,...i->...", diff, diff))
    return best
