"""The original frames of a sequence: its image files, or its video read frame-exactly
(blanketgen.video), checked before any work starts and read at the output size."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from blanketgen.composite import read_original, resized
from blanketgen.datasets.pw3d import IMAGE_ERRORS, DatasetError
from blanketgen.datasets.sequence import ImageFiles, Sequence, VideoFile
from blanketgen.video import VideoError, VideoReader


def frame_path(seq: Sequence, frame: int) -> Path:
    """The image file of ``frame`` (a sequence whose frames are images)."""
    if not isinstance(seq.frames, ImageFiles):
        raise DatasetError(f"{seq.path}: sequence {seq.name} names no image files")
    return seq.frames.paths[frame]


def check_frames(seq: Sequence, n: int) -> None:
    """The image folder must hold a frame for each of the first n poses (the video, a frame
    of the right size for each), before any work starts."""
    if isinstance(seq.frames, VideoFile):
        _check_video(seq, seq.frames, n)
        return
    missing = [f for f in range(n) if not frame_path(seq, f).exists()]
    if missing:
        raise DatasetError(
            f"{seq.path}: {len(missing)} of {n} frames have no image in {frame_path(seq, 0).parent} "
            f"(first missing: {frame_path(seq, missing[0]).name}); the sequence file and the image folder disagree"
        )


def _check_video(seq: Sequence, frames: VideoFile, n: int) -> None:
    try:
        video = _video(frames.path)
        count, size = len(video), video.size
    except VideoError as err:
        raise DatasetError(f"{err} (the frames of sequence {seq.name})") from None
    last = int(np.max(frames.indices[:n])) if n else -1
    if last >= count:
        raise DatasetError(
            f"{frames.path}: has {count} frames, sequence {seq.name} ({seq.path}) needs frame {last}; "
            "the video and the poses disagree"
        )
    if seq.image_size is not None and tuple(size) != tuple(seq.image_size):
        raise DatasetError(
            f"{frames.path}: its frames are {size[0]}x{size[1]}, sequence {seq.name} says "
            f"{seq.image_size[0]}x{seq.image_size[1]} ({seq.path})"
        )


_VIDEOS: dict[Path, VideoReader] = {}
_OPEN_VIDEOS = 4  # readers kept open per process (a seek within one is cheap, opening is not)


def _video(path: Path) -> VideoReader:
    """This process's reader of ``path``, opened once (the oldest closed past _OPEN_VIDEOS)."""
    path = Path(path)
    if path not in _VIDEOS:
        _VIDEOS[path] = VideoReader(path)
        while len(_VIDEOS) > _OPEN_VIDEOS:
            _VIDEOS.pop(next(iter(_VIDEOS))).close()
    return _VIDEOS[path]


def load_frame(seq: Sequence, frame: int, size: tuple[int, int]) -> np.ndarray:
    """Sequence frame ``frame`` as (H, W, 3) uint8 at ``size``: its image file, or its video
    frame (frame-exact, blanketgen.video), resampled as composite.read_original does."""
    if isinstance(seq.frames, VideoFile):
        try:
            return resized(_video(seq.frames.path).read(int(seq.frames.indices[frame])), size)
        except VideoError as err:
            raise DatasetError(f"{err} (frame {frame} of sequence {seq.name})") from None
    if not isinstance(seq.frames, ImageFiles):
        raise DatasetError(f"{seq.path}: sequence {seq.name} names neither image files nor a video")
    path = frame_path(seq, frame)
    try:
        return read_original(path, size)
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing frame {frame} of sequence {seq.name}") from None
    except IMAGE_ERRORS as err:
        raise DatasetError(
            f"{path}: unreadable frame {frame} of sequence {seq.name} ({type(err).__name__}: {err})"
        ) from None
