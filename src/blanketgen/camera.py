"""Every camera convention in one place.

3DPW / OpenCV: x right, y down, z forward; extrinsics map world -> camera,
``x_cam = R x_world + t``. Blender: the camera looks down its local -Z with +Y up, and
its pose is a camera -> world matrix. Pixel centres: OpenCV's u = fx x / z + cx puts the
first pixel's centre at 0, Blender's raster at 0.5; ``blender_lens`` adds that half pixel
to the shifts so a joint lands on the same pixel in both (tests/test_blender.py renders
one and checks).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

# OpenCV camera axes expressed in Blender camera axes (flip y and z).
_CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height``."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_matrix(cls, K: np.ndarray, width: int, height: int) -> Intrinsics:
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3):
            raise ValueError(f"cam_intrinsics must be 3x3, got shape {K.shape}")
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), int(width), int(height))

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera for a resized image (pixels scale, the field of view does not)."""
        sx, sy = width / self.width, height / self.height
        # Scale about pixel edges, not centres: (c + 0.5) * s - 0.5.
        return Intrinsics(
            self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5, width, height
        )


def project(points_cam: np.ndarray, K: Intrinsics) -> np.ndarray:
    """(..., 3) camera-frame points -> (..., 2) pixel coordinates."""
    p = np.asarray(points_cam, dtype=np.float64)
    z = p[..., 2]
    return np.stack([K.fx * p[..., 0] / z + K.cx, K.fy * p[..., 1] / z + K.cy], axis=-1)


def project_distorted(points_cam: np.ndarray, K: Intrinsics, dist: np.ndarray | None) -> np.ndarray:
    """(..., 3) camera-frame points -> (..., 2) pixels through a lens with OpenCV's distortion
    ``dist``: (k1, k2, p1, p2, k3), or with the rational and thin-prism terms (k4, k5, k6,
    s1, s2, s3, s4) after them (8 or 12 values; Fit3D's lens needs the thin prism), applied to
    the normalised coordinates as ``cv2.projectPoints`` does; None: a pinhole."""
    if dist is None:
        return project(points_cam, K)
    d = np.zeros(12)
    given = np.asarray(dist, dtype=np.float64).ravel()
    if given.size not in (5, 8, 12):
        raise ValueError(f"lens distortion must have 5, 8 or 12 of OpenCV's coefficients, got {given.size}")
    d[: given.size] = given
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = d
    p = np.asarray(points_cam, dtype=np.float64)
    x, y = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
    r2 = x * x + y * y
    radial = (1 + k1 * r2 + k2 * r2**2 + k3 * r2**3) / (1 + k4 * r2 + k5 * r2**2 + k6 * r2**3)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r2**2
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r2**2
    return np.stack([K.fx * xd + K.cx, K.fy * yd + K.cy], axis=-1)


def world_to_camera(points_world: np.ndarray, extrinsic: np.ndarray) -> np.ndarray:
    """Apply a 4x4 world -> camera matrix to (..., 3) points."""
    E = np.asarray(extrinsic, dtype=np.float64)
    return np.asarray(points_world, dtype=np.float64) @ E[:3, :3].T + E[:3, 3]


def camera_center(extrinsic: np.ndarray) -> np.ndarray:
    E = np.asarray(extrinsic, dtype=np.float64)
    return -E[:3, :3].T @ E[:3, 3]


def pin_extrinsics(extrinsics: np.ndarray, root_world: np.ndarray) -> np.ndarray:
    """Re-pose the camera for a subject pinned at the origin (dissertation 4.3).

    With x' = x - p_t the subject's root sits at the origin every frame; keeping
    x_cam unchanged needs t' = R p_t + t.  (N, 4, 4), (N, 3) -> (N, 4, 4).
    """
    E = np.array(extrinsics, dtype=np.float64, copy=True)
    E[:, :3, 3] = np.einsum("nij,nj->ni", E[:, :3, :3], root_world) + E[:, :3, 3]
    return E


def blender_camera_matrix(extrinsic: np.ndarray) -> np.ndarray:
    """World -> OpenCV-camera extrinsic to Blender's camera -> world matrix (4x4).

    This is the dissertation's W of section 4.3 (rows 2 and 3 of R negated), inverted
    into the camera-to-world form Blender's ``matrix_world`` wants.
    """
    E = np.asarray(extrinsic, dtype=np.float64)
    R, t = E[:3, :3], E[:3, 3]
    M = np.eye(4)
    M[:3, :3] = R.T @ _CV_TO_BLENDER
    M[:3, 3] = -R.T @ t
    return M


@dataclass(frozen=True)
class BlenderLens:
    """Blender camera data settings equivalent to an OpenCV intrinsic matrix."""

    sensor_width_mm: float
    lens_mm: float
    shift_x: float
    shift_y: float
    pixel_aspect_x: float
    pixel_aspect_y: float


def blender_lens(K: Intrinsics, sensor_width_mm: float = 36.0) -> BlenderLens:
    """Intrinsics -> Blender lens with sensor_fit HORIZONTAL.

    Blender measures shifts in units of the fitted dimension (the width here). Its pixel
    centres sit at i + 0.5, OpenCV's at i, hence the half-pixel in the shifts.
    """
    W, H = K.width, K.height
    lens = K.fx * sensor_width_mm / W
    shift_x = (W / 2.0 - (K.cx + 0.5)) / W
    shift_y = ((K.cy + 0.5) - H / 2.0) / W
    # fy != fx: stretch pixels vertically; Blender keeps fx and scales y by x/y aspect.
    aspect_y = K.fx / K.fy
    if aspect_y >= 1.0:
        return BlenderLens(sensor_width_mm, lens, shift_x, shift_y, 1.0, aspect_y)
    return BlenderLens(sensor_width_mm, lens, shift_x, shift_y, 1.0 / aspect_y, 1.0)


def gl_projection(K: Intrinsics, near: float, far: float) -> np.ndarray:
    """4x4 OpenGL clip matrix for OpenCV camera-frame points (x right, y down, z forward),
    with OpenCV's pixel centres (u = fx x / z + cx at column u, centre of pixel u at u + 0.5
    in GL's window coordinates) and image row 0 at the top: a framebuffer read back with
    its rows reversed is the image."""
    W, H = K.width, K.height
    P = np.zeros((4, 4))
    P[0, 0], P[0, 2] = 2.0 * K.fx / W, 2.0 * (K.cx + 0.5) / W - 1.0
    P[1, 1], P[1, 2] = -2.0 * K.fy / H, 1.0 - 2.0 * (K.cy + 0.5) / H
    P[2, 2], P[2, 3] = (far + near) / (far - near), -2.0 * far * near / (far - near)
    P[3, 2] = 1.0
    return P


def smpl_to_camera(
    global_orient: np.ndarray, trans: np.ndarray, root_rest: np.ndarray, extrinsic: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Express a SMPL body's global orientation and translation in the camera frame.

    SMPL rotates about its root joint J0, not the origin, so the camera translation is
    ``R (trans + J0) + t - J0`` (DESIGN.md), and the orientation R @ R_global.
    """
    E = np.asarray(extrinsic, dtype=np.float64)
    R, t = E[:3, :3], E[:3, 3]
    orient = Rotation.from_matrix(R @ Rotation.from_rotvec(global_orient).as_matrix()).as_rotvec()
    trans_cam = R @ (np.asarray(trans) + root_rest) + t - root_rest
    return orient, trans_cam


def interpolate_gaps(
    extrinsics: np.ndarray, valid: np.ndarray, max_gap: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fill short runs of invalid camera poses; leave long ones out.

    A run of at most ``max_gap`` invalid frames with valid frames on both sides gets its
    rotation by slerp and its camera centre linearly between them (the dissertation froze the
    last valid pose, which made those videos unusable). Longer runs, and runs at either end,
    stay unusable: segments are cut there. Returns the (N, 4, 4) track, the usable mask
    and the interpolated mask.
    """
    from scipy.spatial.transform import Slerp

    E = np.array(extrinsics, dtype=np.float64, copy=True)
    valid = np.asarray(valid, dtype=bool)
    usable = valid.copy()
    interpolated = np.zeros_like(valid)
    idx = np.where(valid)[0]
    for a, b in itertools.pairwise(idx):
        gap = b - a - 1
        if gap == 0 or gap > max_gap:
            continue
        frames = np.arange(a + 1, b)
        w = (frames - a) / (b - a)
        rots = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([E[a, :3, :3], E[b, :3, :3]])))(w).as_matrix()
        centres = (1 - w)[:, None] * camera_center(E[a]) + w[:, None] * camera_center(E[b])
        E[frames, :3, :3] = rots
        E[frames, :3, 3] = -np.einsum("nij,nj->ni", rots, centres)
        E[frames, 3] = [0.0, 0.0, 0.0, 1.0]
        usable[frames] = True
        interpolated[frames] = True
    return E, usable, interpolated
