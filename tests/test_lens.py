"""The lens warp: a pinhole render carried into the distorted frame lands where OpenCV's
projection through the same lens puts it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from blanketgen.camera import Intrinsics
from blanketgen.datasets.fit3d import opencv_distortion
from blanketgen.lens import lens_warp, undistort_normalized

# Fit3D's lens (Human3.6M's k and p as OpenCV's 12 coefficients), a strong barrel.
DIST = opencv_distortion(np.array([-0.4, 0.15, -0.02]), np.array([0.004, -0.003]))
K = Intrinsics(70.0, 71.0, 40.3, 29.6, 80, 60)


def test_undistortion_matches_opencv() -> None:
    rng = np.random.default_rng(0)
    xd = rng.uniform(-0.55, 0.55, size=(200, 2))
    x, y = undistort_normalized(xd[:, 0], xd[:, 1], DIST)
    ref = cv2.undistortPointsIter(
        xd[:, None], np.eye(3), DIST, None, None, (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    )[:, 0]
    assert np.abs(np.stack([x, y], axis=1) - ref).max() < 1e-6
    assert np.abs(ref - xd).max() > 0.02  # the lens matters here


def test_a_dot_on_the_pinhole_canvas_lands_at_opencvs_distorted_projection() -> None:
    warp = lens_warp(K, DIST)
    assert warp is not None
    c = warp.canvas
    assert (c.width, c.height) > (K.width, K.height)  # barrel: the corners' rays run past the pinhole image
    X = np.array([[0.45, -0.32, 1.0]])  # towards the top-right corner
    u0, v0 = c.fx * X[0, 0] / X[0, 2] + c.cx, c.fy * X[0, 1] / X[0, 2] + c.cy
    yy, xx = np.mgrid[0 : c.height, 0 : c.width]
    dot = np.exp(-((xx - u0) ** 2 + (yy - v0) ** 2) / (2 * 1.5**2)).astype(np.float32)
    out = warp.warp(dot)
    yy, xx = np.mgrid[0 : K.height, 0 : K.width]
    centroid = np.array([(out * xx).sum(), (out * yy).sum()]) / out.sum()
    expected, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K.matrix, DIST)
    pinhole = np.array([K.fx * X[0, 0] + K.cx, K.fy * X[0, 1] + K.cy])
    assert np.abs(centroid - expected[0, 0]).max() < 0.3
    assert np.abs(pinhole - expected[0, 0]).max() > 2.0
    # The frame's corners show the canvas, not its border: no pixel goes without blanket.
    assert (warp.map_xy >= 0).all() and (warp.map_xy[0] <= c.width - 1).all() and (warp.map_xy[1] <= c.height - 1).all()


def test_rgba_is_warped_premultiplied() -> None:
    """Half of a red blanket's edge pixel is nothing: it stays red, less opaque, not darker."""
    warp = lens_warp(K, DIST)
    assert warp is not None
    rgba = np.zeros((warp.canvas.height, warp.canvas.width, 4), np.float32)
    yy, xx = np.mgrid[0 : warp.canvas.height, 0 : warp.canvas.width]
    rgba[xx + 0.37 * yy < 0.5 * warp.canvas.width] = (1.0, 0.0, 0.0, 1.0)  # a slanted edge, off the pixel grid
    out = warp.warp_rgba(rgba)
    edge = (out[..., 3] > 0.05) & (out[..., 3] < 0.95)
    assert edge.any() and np.allclose(out[edge, 0], 1.0, atol=1e-4)


def test_a_pinhole_needs_no_warp_and_a_folding_lens_is_refused() -> None:
    assert lens_warp(K, None) is None and lens_warp(K, np.zeros(5)) is None
    with pytest.raises(ValueError, match=r"lens distortion .* 80x60"):
        lens_warp(K, np.array([-3.0, 0.0, 0.0, 0.0, 0.0]))
