"""Pose models for the baseline's tests, importable as ``--model pose_stubs:FUNC``."""

import numpy as np


def sixteen_points(rgb: np.ndarray, bbox) -> np.ndarray:
    """A broken model: 16 keypoints instead of COCO's 17."""
    return np.zeros((16, 3))


def bbox_centre(rgb: np.ndarray, bbox) -> np.ndarray:
    """Every keypoint at the bbox's centre, score 0.5: a model that ignores the image."""
    x, y, w, h = bbox
    return np.tile([x + w / 2, y + h / 2, 0.5], (17, 1))


MARKER_GREEN = 255  # labelling tests draw joint k as a small square of red (k + 1) * 12, green 255


def markers(rgb: np.ndarray, bbox) -> np.ndarray:
    """A model that finds the labelling tests' joint markers: each joint at its marker's
    centre, score 0.95; a joint whose marker is covered at the box's centre, score 0.1."""
    x, y, w, h = bbox
    out = np.tile([x + w / 2, y + h / 2, 0.1], (17, 1))
    green = rgb[..., 1] == MARKER_GREEN
    for k in range(17):
        ys, xs = np.nonzero(green & (rgb[..., 0] == (k + 1) * 12))
        if len(xs):
            out[k] = [xs.mean(), ys.mean(), 0.95]
    return out
