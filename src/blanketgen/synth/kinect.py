"""BlanketSet's camera: an Azure Kinect DK above the bed, modelled from its published geometry.

The dissertation gives the recorder's settings (``k4arecorder -d NFOV_2X2BINNED -r 30``) and no
colour mode, so the colour stream was k4arecorder's default, 1080p. From the Azure Kinect
DK hardware specification:

- colour camera, 16:9 modes: 90 x 59 degrees field of view; 1920 x 1080 at 1080p;
- depth camera, NFOV 2x2 binned: 320 x 288 pixels, 75 x 65 degrees, 0.5-5.46 m;
- the depth camera is tilted 6 degrees downward relative to the colour camera and sits
  about 32 mm beside it (the factory calibration of a unit gives the exact offset; the
  model takes 32 mm along the colour camera's x axis).

Intrinsics are the pinhole camera with those fields of view, principal point at the centre
(a unit's calibration has it within a few pixels of it, and no lens distortion is modelled).
Mounting: the dissertation does not say; ``MOUNT_HEIGHT_M`` above the mattress, straight down over
the bed's middle (EMU cameras look down on the bed from the ceiling or a wall arm), the
image's long side along the bed, the head at the image's left. At 1.9 m the colour image
spans 3.8 x 2.1 m of the mattress plane, the whole bed with margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from blanketgen.camera import Intrinsics

COLOR_SIZE = (1920, 1080)
COLOR_FOV_DEG = (90.0, 59.0)
DEPTH_SIZE = (320, 288)
DEPTH_FOV_DEG = (75.0, 65.0)
DEPTH_RANGE_M = (0.5, 5.46)
DEPTH_TILT_DEG = 6.0
DEPTH_OFFSET_M = 0.032
MOUNT_HEIGHT_M = 1.9


def pinhole(size: tuple[int, int], fov_deg: tuple[float, float]) -> Intrinsics:
    """The pinhole camera of ``size`` pixels whose full fields of view are ``fov_deg``."""
    w, h = size
    fx = (w / 2) / np.tan(np.deg2rad(fov_deg[0]) / 2)
    fy = (h / 2) / np.tan(np.deg2rad(fov_deg[1]) / 2)
    return Intrinsics(float(fx), float(fy), (w - 1) / 2, (h - 1) / 2, w, h)


def color_intrinsics(size: tuple[int, int] | None = None) -> Intrinsics:
    """The colour camera, optionally scaled to an output ``size`` (same field of view)."""
    K = pinhole(COLOR_SIZE, COLOR_FOV_DEG)
    return K if size is None else K.scaled(*size)


def depth_intrinsics() -> Intrinsics:
    return pinhole(DEPTH_SIZE, DEPTH_FOV_DEG)


@dataclass(frozen=True)
class KinectMount:
    """World -> OpenCV camera extrinsics of both cameras (world Y up, mattress top y = 0,
    the head toward -Z)."""

    color: np.ndarray  # (4, 4)
    depth: np.ndarray  # (4, 4)


def _rot_x(deg: float) -> np.ndarray:
    c, s = np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def mount(centre: np.ndarray, height_m: float = MOUNT_HEIGHT_M) -> KinectMount:
    """The Kinect ``height_m`` above ``centre`` (a point on the mattress), looking straight
    down: camera x (image right) toward the feet (+Z), y (image down) along world -X, z
    (forward) down."""
    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # rows: camera axes in world
    c = np.asarray(centre, dtype=np.float64) + [0.0, height_m, 0.0]
    E = np.eye(4)
    E[:3, :3] = R
    E[:3, 3] = -R @ c
    # The depth camera: beside the colour one along its x, tilted 6 degrees "down" (toward
    # the colour image's +y) about its x axis.
    D = np.eye(4)
    D[:3, :3] = _rot_x(DEPTH_TILT_DEG) @ R
    D[:3, 3] = -D[:3, :3] @ (c + DEPTH_OFFSET_M * R[0])
    return KinectMount(E, D)
