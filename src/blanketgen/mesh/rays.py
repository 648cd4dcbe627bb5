"""Rays from the origin against triangles (Möller-Trumbore): where each ray first meets a surface."""

from __future__ import annotations

import numpy as np


def ray_hits(directions: np.ndarray, triangles: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Möller-Trumbore from the origin: (R, 3) ray directions, (F, 3, 3) triangles ->
    (R, F) ray parameter t of each hit (the point t * direction), inf where none."""
    d = np.asarray(directions, dtype=np.float64)[:, None, :]
    a, b, c = (np.asarray(triangles, dtype=np.float64)[None, :, k] for k in range(3))
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = (e1 * p).sum(-1)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = -a
    u = (s * p).sum(-1) * inv
    q = np.cross(s, e1)
    v = (d * q).sum(-1) * inv
    t = (e2 * q).sum(-1) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps)
    return np.where(hit, t, np.inf)


def first_hit(directions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(R,) smallest positive t of each ray's hits (inf where none)."""
    return ray_hits(directions, triangles).min(axis=1)
