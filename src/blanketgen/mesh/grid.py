"""Flat quad grids (the blanket's cloth before it is placed) and their triangles."""

from __future__ import annotations

import numpy as np


def grid(size: tuple[float, float], quads: int) -> tuple[np.ndarray, np.ndarray]:
    """A (quads+1)^2 vertex grid in local (u, w) coordinates, centred, and its quads."""
    L, W = size
    u = np.linspace(-L / 2, L / 2, quads + 1)
    w = np.linspace(-W / 2, W / 2, quads + 1)
    uu, ww = np.meshgrid(u, w, indexing="ij")
    verts = np.stack([uu.ravel(), ww.ravel(), np.zeros(uu.size)], axis=1)
    idx = np.arange((quads + 1) ** 2).reshape(quads + 1, quads + 1)
    q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return verts, q


def quads_to_triangles(quads: np.ndarray) -> np.ndarray:
    """(Q, 4) quads -> (2Q, 3) triangles, each quad split along its 0-2 diagonal."""
    q = np.asarray(quads)
    return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
