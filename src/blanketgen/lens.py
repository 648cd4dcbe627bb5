"""A distorting lens as a warp of pinhole images.

The simulation and the renderers see a distortion-free pinhole; a dataset whose frames came
through a real lens (Fit3D's, OpenCV's coefficients) gets its blanket layer, and the label
maps read off it, carried into the distorted image: output pixel p shows what the pinhole
sees along p's ray (its undistorted position). The pinhole is rendered on a canvas grown
to hold every output pixel's ray, so no corner of the frame lacks blanket.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import map_coordinates

from blanketgen.camera import Intrinsics, project, project_distorted

# The canvas may be at most this many times the output's side (a lens whose corners' rays
# run further out than that is refused: its polynomial has folded over).
MAX_CANVAS_GROWTH = 3.0
_ITERATIONS = 40  # fixed-point steps of the undistortion (OpenCV's undistortPoints uses 5 by default)


def _distort_normalized(x: np.ndarray, y: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's distortion of normalised coordinates (as camera.project_distorted)."""
    pts = np.stack([x, y, np.ones_like(x)], axis=-1)
    uv = project_distorted(pts, Intrinsics(1.0, 1.0, 0.0, 0.0, 1, 1), dist)
    return uv[..., 0], uv[..., 1]


def undistort_normalized(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The normalised pinhole coordinates (x, y) whose distortion is (xd, yd): Newton's method
    on the forward model, started at (xd, yd), with a numerical Jacobian."""
    x, y = np.array(xd, dtype=np.float64), np.array(yd, dtype=np.float64)
    h = 1e-7
    for _ in range(_ITERATIONS):
        fx, fy = _distort_normalized(x, y, dist)
        ex, ey = fx - xd, fy - yd
        if max(float(np.abs(ex).max(initial=0.0)), float(np.abs(ey).max(initial=0.0))) < 1e-12:
            break
        ax, ay = _distort_normalized(x + h, y, dist)
        bx, by = _distort_normalized(x, y + h, dist)
        j11, j21, j12, j22 = (ax - fx) / h, (ay - fy) / h, (bx - fx) / h, (by - fy) / h
        det = j11 * j22 - j12 * j21
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        x, y = x - (j22 * ex - j12 * ey) / det, y - (j11 * ey - j21 * ex) / det
    return x, y


@dataclass(frozen=True, eq=False)
class LensWarp:
    """The output camera ``K`` (pinhole part, at the output size) with distortion ``dist``
    (OpenCV's 5, 8 or 12 coefficients); ``canvas``: the pinhole camera to render with (K's
    focal lengths, an image grown to hold every output pixel's ray); ``map_xy`` (2, H, W):
    the canvas pixel (x, y) each output pixel shows."""

    K: Intrinsics
    dist: np.ndarray
    canvas: Intrinsics
    map_xy: np.ndarray

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points -> (..., 2) pixels of the distorted output image."""
        return project_distorted(points_cam, self.K, self.dist)

    def on_canvas(self, points_cam: np.ndarray) -> np.ndarray:
        """(...,) whether each point's ray lies inside the canvas (no point outside it shows
        in the output, whatever its distorted position: the polynomial folds over there)."""
        uv = project(points_cam, self.canvas)
        c = self.canvas
        return (
            (uv[..., 0] >= -0.5) & (uv[..., 0] < c.width - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] < c.height - 0.5)
        )

    def warp(self, image: np.ndarray, nearest: bool = False, fill: float = 0.0) -> np.ndarray:
        """A canvas image (Hc, Wc) or (Hc, Wc, C) -> the output's (H, W[, C]), bilinear (or
        ``nearest``), ``fill`` outside the canvas."""
        img = np.asarray(image)
        order = 0 if nearest else 1
        if img.ndim == 2:
            return map_coordinates(img, self.map_xy[::-1], order=order, mode="constant", cval=fill).astype(img.dtype)
        return np.stack(
            [
                map_coordinates(img[..., k], self.map_xy[::-1], order=order, mode="constant", cval=fill)
                for k in range(img.shape[-1])
            ],
            axis=-1,
        ).astype(img.dtype)

    def warp_rgba(self, rgba: np.ndarray) -> np.ndarray:
        """A straight-alpha float render (Hc, Wc, 4) -> the output's, its colour interpolated
        premultiplied (no dark fringe where the blanket's edge meets nothing)."""
        rgba = np.asarray(rgba, dtype=np.float32)
        pre = np.concatenate([rgba[..., :3] * rgba[..., 3:4], rgba[..., 3:4]], axis=-1)
        out = self.warp(pre)
        a = out[..., 3:4]
        rgb = np.where(a > 1e-6, out[..., :3] / np.maximum(a, 1e-6), 0.0)
        return np.concatenate([np.clip(rgb, 0.0, 1.0), np.clip(a, 0.0, 1.0)], axis=-1).astype(np.float32)


def lens_warp(K: Intrinsics, dist: np.ndarray | None) -> LensWarp | None:
    """The warp of an output camera ``K`` through ``dist``; None for a pinhole (no or all-zero
    coefficients). Raises ValueError for a lens whose output corners' rays cannot be found or
    run beyond MAX_CANVAS_GROWTH times the image."""
    if dist is None or not np.any(dist):
        return None
    dist = np.asarray(dist, dtype=np.float64).ravel()
    W, H = K.width, K.height
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    x, y = undistort_normalized((u - K.cx) / K.fx, (v - K.cy) / K.fy, dist)
    back_u, back_v = _distort_normalized(x, y, dist)
    err = np.hypot(K.fx * back_u + K.cx - u, K.fy * back_v + K.cy - v)
    if not np.isfinite(err).all() or err.max() > 1e-3:
        raise ValueError(
            f"the lens distortion {np.round(dist, 5).tolist()} cannot be undone over the whole {W}x{H} image "
            f"(off by up to {float(np.nanmax(err)):.2g} px): its model folds over inside the frame"
        )
    px, py = K.fx * x + K.cx, K.fy * y + K.cy  # pinhole pixels, on K's own grid
    x0, x1 = int(np.floor(px.min())) - 1, int(np.ceil(px.max())) + 1
    y0, y1 = int(np.floor(py.min())) - 1, int(np.ceil(py.max())) + 1
    x0, y0, x1, y1 = min(x0, 0), min(y0, 0), max(x1, W - 1), max(y1, H - 1)
    cw, ch = x1 - x0 + 1, y1 - y0 + 1
    if cw > MAX_CANVAS_GROWTH * W or ch > MAX_CANVAS_GROWTH * H:
        raise ValueError(
            f"the lens distortion {np.round(dist, 5).tolist()} sends the {W}x{H} image's corners' rays over "
            f"{MAX_CANVAS_GROWTH:g} times its size ({cw}x{ch} px): too strong to render as a pinhole"
        )
    canvas = Intrinsics(K.fx, K.fy, K.cx - x0, K.cy - y0, cw, ch)
    map_xy = np.stack([px - x0, py - y0]).astype(np.float32)
    return LensWarp(K, dist, canvas, map_xy)
