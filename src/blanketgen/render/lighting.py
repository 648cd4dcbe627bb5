"""The one light of every renderer: a sun over the camera's shoulder (dissertation 4.5), and the
uniform grey world around it. Shared so that Cycles and the raster backend light alike."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.camera import blender_camera_matrix

WORLD_COLOR = (0.35, 0.38, 0.42)  # linear RGB
SUN_ANGLE_DEG = 10.0
SKIN = ((0.8, 0.6, 0.5), 0.6)  # base colour (linear), roughness
SHEET = ((0.85, 0.85, 0.82), 0.9)


def sun_matrix(extrinsic: np.ndarray) -> np.ndarray:
    """The sun's object matrix (Blender axes): its light travels along its local -Z, the
    view direction turned 30 and 20 degrees about the camera's x and y axes (about 35
    degrees off it), so the blanket's folds show."""
    M = blender_camera_matrix(extrinsic)
    tilt = Rotation.from_euler("xy", [-30, 20], degrees=True).as_matrix()
    out = np.eye(4)
    out[:3, :3] = M[:3, :3] @ tilt
    return out


def sun_direction(extrinsic: np.ndarray) -> np.ndarray:
    """(3,) unit world direction the sun's light travels in."""
    d = sun_matrix(extrinsic)[:3, :3] @ np.array([0.0, 0.0, -1.0])
    return d / np.linalg.norm(d)
