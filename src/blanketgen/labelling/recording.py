"""A recording to annotate: a folder of frames (its image files in name order) or a video
file PyAV can read (an Azure Kinect ``.mkv``'s colour track included), read frame by frame.

Optical flow reads the same frames again and again (forward, backward, once per correction),
so the grey frames of the last reads are kept; walking a video backward, the frames before are
decoded in blocks, in order (a video seeks to a key frame and decodes forward to each frame)."""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path
from typing import Self

import cv2
import numpy as np

from blanketgen.video import VideoError, VideoReader

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
FOLDER_FPS = 30.0  # a folder of frames says no frame rate; the Azure Kinect's colour default
GRAY_CACHE = 128  # grey frames kept for flow (~265 MB at 1920x1080)
BACK_BLOCK = 48  # walking a video backward, the frames before are decoded this many at a time, in order


class RecordingError(ValueError):
    """A recording that cannot be read as asked: the message names the file (and the frame)."""


class Recording:
    """The frames of one recording by index: ``read(i)`` RGB (H, W, 3) uint8, ``gray(i)``
    (H, W) uint8; ``size`` is (width, height)."""

    def __init__(self, path: Path, frames: list[Path] | None, video: VideoReader | None, fps: float) -> None:
        self.path = path
        self._files = frames
        self._video = video
        self.fps = fps
        self._gray: OrderedDict[int, np.ndarray] = OrderedDict()
        self.size: tuple[int, int] = video.size if video is not None else self._first_size()

    @classmethod
    def open(cls, path: Path | str, fps: float | None = None) -> Recording:
        """A folder of image files or a video file; ``fps`` overrides a folder's default rate."""
        path = Path(path)
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
            if not files:
                raise RecordingError(f"{path}: a folder with no frames ({', '.join(IMAGE_SUFFIXES)} files)")
            return cls(path, files, None, fps or FOLDER_FPS)
        if not path.exists():
            raise RecordingError(f"{path}: no such recording (a folder of frames or a video file)")
        try:
            video = VideoReader(path)
            n = len(video)
        except VideoError as e:
            raise RecordingError(str(e)) from None
        if n == 0:
            video.close()
            raise RecordingError(f"{path}: a video with no frames")
        return cls(path, None, video, fps or video.fps)

    def __len__(self) -> int:
        return len(self._files) if self._files is not None else len(self._video)  # type: ignore[arg-type]

    def name(self, i: int) -> str:
        """Frame i's file name in a folder, or ``<video>#i``: what an export calls the image."""
        return self._files[i].name if self._files is not None else f"{self.path.name}#{i:06d}"

    def _first_size(self) -> tuple[int, int]:
        h, w = self.read(0).shape[:2]
        return (w, h)

    def read(self, i: int) -> np.ndarray:
        """Frame i as RGB (H, W, 3) uint8."""
        if not 0 <= i < len(self):
            raise RecordingError(f"{self.path}: frame {i} asked for, the recording has frames 0-{len(self) - 1}")
        if self._video is not None:
            try:
                return self._video.read(i)
            except VideoError as e:
                raise RecordingError(str(e)) from None
        assert self._files is not None
        bgr = cv2.imread(str(self._files[i]), cv2.IMREAD_COLOR)
        if bgr is None:
            raise RecordingError(f"{self._files[i]}: not an image OpenCV can read (frame {i} of {self.path})")
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        if hasattr(self, "size") and (rgb.shape[1], rgb.shape[0]) != self.size:
            raise RecordingError(
                f"{self._files[i]}: {rgb.shape[1]}x{rgb.shape[0]} px, the recording's frames are "
                f"{self.size[0]}x{self.size[1]} (frame {i} of {self.path})"
            )
        return rgb

    def gray(self, i: int) -> np.ndarray:
        """Frame i in grey (H, W) uint8, as optical flow reads it."""
        g = self._gray.get(i)
        if g is not None:
            self._gray.move_to_end(i)
            return g
        if self._video is not None and i - 1 not in self._gray and i + 1 in self._gray:  # walking backward
            for k in range(max(0, i - BACK_BLOCK + 1), i):
                if k not in self._gray:
                    self._keep(k, cv2.cvtColor(self.read(k), cv2.COLOR_RGB2GRAY))
        g = cv2.cvtColor(self.read(i), cv2.COLOR_RGB2GRAY)
        self._keep(i, g)
        return g

    def _keep(self, i: int, g: np.ndarray) -> None:
        self._gray[i] = g
        self._gray.move_to_end(i)
        if len(self._gray) > GRAY_CACHE:
            self._gray.popitem(last=False)

    def close(self) -> None:
        if self._video is not None:
            self._video.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
