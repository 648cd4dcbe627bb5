"""The cameras a sequence's scene is rendered by (views): its own, or every camera of a
Fit3D subject-action, which see the same world and so share one simulation. Each view is
checked as a sequence is (one camera model, frames for every pose) and carries its own
intrinsics at the output size, lens and camera tracks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from blanketgen.camera import Intrinsics, camera_center, interpolate_gaps
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import DatasetError
from blanketgen.datasets.sequence import ImageFiles, Sequence
from blanketgen.lens import LensWarp, lens_warp
from blanketgen.runner.frames import check_frames


@dataclass
class CameraTrack:
    """One subject's camera: 3DPW's poses with short invalid gaps interpolated."""

    extrinsics: np.ndarray  # (N, 4, 4)
    usable: np.ndarray  # (N,) valid or interpolated
    interpolated: np.ndarray  # (N,)


@dataclass(frozen=True, eq=False)
class View:
    """One camera of the scene: its sequence record (name, frames, camera), the intrinsics
    at the output size, its lens (None: a pinhole) and every subject's camera track."""

    seq: Sequence
    K: Intrinsics
    lens: LensWarp | None
    tracks: list[CameraTrack]


def camera_view(seq: Sequence, cfg: BlanketGenConfig, n: int) -> View:
    """The view of ``seq`` over its first n frames, refused (one line naming the file) when
    its frames or camera cannot be rendered."""
    if seq.image_size is None:
        where = (
            f"{seq.frames.paths[0]}" if isinstance(seq.frames, ImageFiles) else f"imageFiles/{seq.name}/image_00000.jpg"
        )
        raise DatasetError(f"{seq.path}: no images found at {where}")
    intrinsics, dist = _check_cameras(seq)
    check_frames(seq, n)
    size = tuple(cfg.output.size) if cfg.output.size else seq.image_size
    K = Intrinsics.from_matrix(intrinsics, *seq.image_size).scaled(*size)
    try:
        lens = lens_warp(K, dist)
    except ValueError as err:
        raise DatasetError(f"{seq.path}: {err}") from None
    tracks = [
        CameraTrack(*interpolate_gaps(seq.cameras.extrinsics[:n], subject.valid[:n], cfg.camera.max_gap_frames))
        for subject in seq.subjects
    ]
    return View(seq, K, lens, tracks)


def _check_cameras(seq: Sequence) -> tuple[np.ndarray, np.ndarray | None]:
    """The one (3, 3) intrinsics and lens distortion (None: none) of the sequence: the
    runner renders with one camera model."""
    K = seq.cameras.fixed_intrinsics()
    if K is None:
        raise DatasetError(f"{seq.path}: the camera intrinsics change between frames; the runner needs one camera")
    dist = seq.cameras.dist
    if dist is not None and not (dist == dist[0]).all():
        raise DatasetError(f"{seq.path}: the lens distortion changes between frames; the runner needs one lens")
    return K, (dist[0] if dist is not None and dist.any() else None)


def front_view(views: list[View], q: int, frame: int, pelvis: np.ndarray, forward: np.ndarray) -> int:
    """The view whose camera sees subject q most squarely from the front at ``frame``: the
    largest cosine between the body's forward axis and the direction from its pelvis to the
    camera. The bed of a segment seen by several cameras is placed from it."""
    if len(views) == 1:
        return 0
    cos = []
    for view in views:
        to_camera = camera_center(view.tracks[q].extrinsics[frame]) - pelvis
        cos.append(float(forward @ to_camera) / max(float(np.linalg.norm(to_camera)), 1e-9))
    return int(np.argmax(cos))
