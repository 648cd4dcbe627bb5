"""Frame-exact reading of video files with PyAV: frame i of a reader is the i-th frame the
decoder gives from the start, whether it is reached in order or by seeking (a seek lands on
the key frame before it and decodes forward, reading each frame's index off its timestamp).

Fit3D's mp4s, an Azure Kinect ``.mkv``'s colour track and the tests' own small mp4s are read
through it."""

from __future__ import annotations

from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any, Self

import numpy as np


class VideoError(ValueError):
    """A video that cannot be read as asked: the message names the file (and the frame)."""


class VideoReader:
    """The RGB frames (H, W, 3) uint8 of a file's first video stream, by index."""

    def __init__(self, path: Path | str) -> None:
        import av

        self.path = Path(path)
        if not self.path.is_file():
            raise VideoError(f"{self.path}: no such video file")
        try:
            self._container = av.open(str(self.path))
        except av.FFmpegError as e:
            raise VideoError(f"{self.path}: not a video PyAV can read ({e})") from None
        if not self._container.streams.video:
            self._container.close()
            raise VideoError(f"{self.path}: holds no video stream")
        self._stream = self._container.streams.video[0]
        self._stream.thread_type = "AUTO"
        rate = self._stream.average_rate or self._stream.guessed_rate
        if not rate:
            self._container.close()
            raise VideoError(f"{self.path}: its video stream has no frame rate")
        self.fps = float(rate)
        self._rate = Fraction(rate)
        self._base = self._stream.time_base or Fraction(1, 1000)
        self._start = self._stream.start_time or 0
        self.size = (self._stream.codec_context.width, self._stream.codec_context.height)  # (width, height)
        self._frames: Iterator | None = None
        self._next = 0  # the index the running decoder gives next
        self._count: int | None = None

    def __len__(self) -> int:
        """The number of frames (counted from the packets once when the header does not say)."""
        if self._count is None:
            n = self._stream.frames
            if not n:
                with _open(self.path) as c:
                    n = sum(1 for p in c.demux(c.streams.video[0]) if p.size)
            self._count = int(n)
        return self._count

    def _index(self, frame) -> int:
        """The frame's index from its presentation time."""
        if frame.pts is None:
            raise VideoError(f"{self.path}: a frame without a timestamp; cannot seek in it")
        return round((frame.pts - self._start) * self._base * self._rate)

    def _decoder(self) -> Iterator:
        return self._container.decode(self._stream)

    def read(self, i: int) -> np.ndarray:
        """Frame i as RGB (H, W, 3) uint8."""
        if i < 0 or i >= len(self):
            raise VideoError(f"{self.path}: frame {i} asked for, the video has frames 0-{len(self) - 1}")
        if self._frames is None or i < self._next or i > self._next + 30:  # seek: backwards, or far ahead
            target = self._start + int(i / (self._rate * self._base))
            self._container.seek(target, stream=self._stream, backward=True, any_frame=False)
            self._frames = self._decoder()
            self._next = -1  # unknown until the first frame is decoded
        for frame in self._frames:
            k = self._index(frame)
            self._next = k + 1
            if k == i:
                return frame.to_ndarray(format="rgb24")
            if k > i:
                break
        raise VideoError(f"{self.path}: frame {i} could not be decoded")

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self.read(i)

    def close(self) -> None:
        self._container.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _open(path: Path):
    import av

    return av.open(str(path))


def write_video(path: Path | str, frames: list[np.ndarray] | np.ndarray, fps: float, codec: str = "libx264") -> None:
    """RGB frames (N, H, W, 3) uint8 as a video file (even width and height for libx264's yuv420p)."""
    import av

    frames = list(frames)
    if not frames:
        raise VideoError(f"{path}: no frames to write")
    h, w = frames[0].shape[:2]
    with av.open(str(path), mode="w") as c:
        s: Any = c.add_stream(codec, rate=Fraction(fps).limit_denominator(1001))  # a VideoStream
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        s.options = {"crf": "12", "g": "12"}  # near-lossless, key frames often: tests seek into it
        for f in frames:
            for p in s.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(f), format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
