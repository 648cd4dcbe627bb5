"""Vertex normals of a triangle mesh."""

from __future__ import annotations

import numpy as np


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (smooth shading), unit length."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    idx = f.reshape(-1)
    n = np.stack([np.bincount(idx, weights=np.repeat(fn[:, c], 3), minlength=len(v)) for c in range(3)], axis=1)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def grid_normals(vertices: np.ndarray, n: int) -> np.ndarray:
    """``vertex_normals`` of an (n+1) x (n+1) grid triangulated as mesh.subdivision.grid_triangles,
    summed by slicing the grid instead of scattering per face (the raster renderer's blanket,
    every frame)."""
    p = np.asarray(vertices, dtype=np.float64).reshape(n + 1, n + 1, 3)
    diag = p[1:, 1:] - p[:-1, :-1]
    fa = np.cross(p[1:, :-1] - p[:-1, :-1], diag)  # triangle (i, j), (i+1, j), (i+1, j+1)
    fb = np.cross(diag, p[:-1, 1:] - p[:-1, :-1])  # triangle (i, j), (i+1, j+1), (i, j+1)
    both = fa + fb
    out = np.zeros_like(p)
    out[:-1, :-1] += both
    out[1:, 1:] += both
    out[1:, :-1] += fa
    out[:-1, 1:] += fb
    out = out.reshape(-1, 3)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
