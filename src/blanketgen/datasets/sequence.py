"""The sequence record: what every dataset reader produces and the runner consumes.

Dataset-neutral: the people as body-model parameters, one camera per frame in OpenCV's
convention (x right, y down, z forward; world -> camera), the frames' source and rate.
Shapes: N frames, P pose values (SMPL 72, SMPL-X 165), M high-rate samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from blanketgen.datasets.scene_spec import SceneSpec

BODY_MODELS = ("smpl", "smplx")
# Axis-angle values per frame: SMPL's 24 joints; SMPL-X's global orientation, 21 body
# joints, jaw, two eyes and 2 x 15 finger joints.
POSE_SIZE = {"smpl": 72, "smplx": 165}


@dataclass(frozen=True, eq=False)
class Subject:
    """One person of a sequence, as body-model parameters.

    model: ``"smpl"`` or ``"smplx"``; betas (B,) shape coefficients (SMPL's first 10);
    gender ``"m"``, ``"f"`` or ``"n"`` (neutral); poses (N, P) axis-angle, the global
    orientation first, in the world frame; trans (N, 3) metres; valid (N,) bool, the frames
    whose pose and camera the dataset vouches for; joints_world (N, J, 3) the dataset's own
    joints (3DPW's SMPL joints) or None; poses2d (N, 3, 18) 2D detections (x, y, confidence
    of OpenPose's 18 COCO joints, pixels of the original frames) or None; poses_60hz (M, P)
    and trans_60hz (M, 3) the same motion at 60 Hz, or None; root_world (N, 3) the body's
    root joint (SMPL's pelvis) in world metres where the dataset places it (Fit3D: from its
    hip joints, for a body posed without SMPL-X's files), or None: trans plus the model's
    rest pelvis.
    """

    model: str
    betas: np.ndarray
    gender: str
    poses: np.ndarray
    trans: np.ndarray
    valid: np.ndarray
    joints_world: np.ndarray | None = None
    poses2d: np.ndarray | None = None
    poses_60hz: np.ndarray | None = None
    trans_60hz: np.ndarray | None = None
    root_world: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Cameras:
    """The camera of every frame: K (N, 3, 3) intrinsics in pixels of the original frames;
    R (N, 3, 3) and t (N, 3) world -> camera (x_cam = R x_world + t); dist (N, 5) OpenCV's
    lens distortion (k1, k2, p1, p2, k3), or (N, 12) OpenCV's longer vector (then k4, k5, k6
    and the thin-prism s1..s4), or None for a distortion-free lens."""

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    dist: np.ndarray | None = None

    @cached_property
    def extrinsics(self) -> np.ndarray:
        """(N, 4, 4) world -> camera matrices."""
        E = np.zeros((len(self.R), 4, 4))
        E[:, :3, :3], E[:, :3, 3], E[:, 3, 3] = self.R, self.t, 1.0
        return E

    def fixed_intrinsics(self) -> np.ndarray | None:
        """The (3, 3) intrinsics when every frame has the same, else None (a zooming camera)."""
        return self.K[0] if (self.K == self.K[0]).all() else None


@dataclass(frozen=True)
class ImageFiles:
    """Frames as one image file each, in frame order."""

    paths: tuple[Path, ...]


@dataclass(frozen=True, eq=False)
class VideoFile:
    """Frames from one video file: indices (N,) the video frame each sequence frame is."""

    path: Path
    indices: np.ndarray


@dataclass(frozen=True, eq=False)
class Sequence:
    """One recorded sequence: its subjects, cameras and frames, at ``fps`` frames a second.

    path: the file it was read from (named in every error); frames: where the images are,
    or None when the dataset's frames are not there; image_size (width, height) of the
    original frames, or None when unknown; frame_60hz (N,) the 60 Hz sample each frame
    was taken at, or None; scene: a synthetic recording's scene, or None.
    """

    name: str
    split: str
    path: Path
    fps: float
    subjects: tuple[Subject, ...]
    cameras: Cameras
    frames: ImageFiles | VideoFile | None = None
    image_size: tuple[int, int] | None = None
    frame_60hz: np.ndarray | None = None
    scene: SceneSpec | None = None

    @property
    def num_frames(self) -> int:
        return int(self.cameras.R.shape[0])

    @property
    def num_subjects(self) -> int:
        return len(self.subjects)
