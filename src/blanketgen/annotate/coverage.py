"""How much of a subject the blanket hides, read off our own render.

The body is a holdout, so where it is in front of the blanket the render's alpha is 0,
and where the blanket is in front of it alpha is 1: a body point is under the blanket
exactly when it projects onto blanket alpha. Coverage samples the subject's vertices that
face the camera (self-occlusion by the body itself is not modelled).
"""

from __future__ import annotations

import numpy as np

from blanketgen.camera import Intrinsics, project
from blanketgen.simulate.quality import vertex_normals


def blanket_coverage(alpha: np.ndarray, vertices_cam: np.ndarray, faces: np.ndarray, K: Intrinsics, threshold: float = 0.5) -> float:
    """Fraction (0-1) of camera-facing, in-image body vertices that lie under blanket pixels.

    alpha (H, W) of the blanket render, vertices_cam (V, 3) in the camera frame. NaN when
    no vertex of the subject is in view.
    """
    v = np.asarray(vertices_cam, dtype=np.float64)
    facing = (vertex_normals(v, faces) * v).sum(1) < 0  # normal against the viewing ray
    uv = np.rint(project(v, K)).astype(int)
    inside = (v[:, 2] > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < K.width) & (uv[:, 1] >= 0) & (uv[:, 1] < K.height)
    sel = facing & inside
    if not sel.any():
        return float("nan")
    return float((alpha[uv[sel, 1], uv[sel, 0]] > threshold).mean())
