"""Pose models for the baseline's tests, importable as ``--model pose_stubs:FUNC``."""

import numpy as np


def sixteen_points(rgb: np.ndarray, bbox) -> np.ndarray:
    """A broken model: 16 keypoints instead of COCO's 17."""
    return np.zeros((16, 3))


def bbox_centre(rgb: np.ndarray, bbox) -> np.ndarray:
    """Every keypoint at the bbox's centre, score 0.5: a model that ignores the image."""
    x, y, w, h = bbox
    return np.tile([x + w / 2, y + h / 2, 0.5], (17, 1))
