"""blanketgen.video: frame i is the i-th frame, read in order or by seeking, and bad files are one clear error."""

from __future__ import annotations

import numpy as np
import pytest

from blanketgen.video import VideoError, VideoReader, write_video


def _frames(n: int, h: int = 48, w: int = 64) -> np.ndarray:
    """Frames whose index is written in their brightness: frame i is flat grey 8 i + 20."""
    return np.stack([np.full((h, w, 3), 8 * i + 20, np.uint8) for i in range(n)])


def _index(rgb: np.ndarray) -> int:
    return round((float(rgb.mean()) - 20) / 8)


@pytest.fixture
def clip(tmp_path):
    path = tmp_path / "clip.mp4"
    write_video(path, _frames(25), fps=50)
    return path


def test_sequential_read_gives_every_frame_in_order(clip):
    with VideoReader(clip) as v:
        assert len(v) == 25 and v.size == (64, 48) and v.fps == pytest.approx(50)
        assert [_index(f) for f in v] == list(range(25))


def test_random_access_seeks_to_the_exact_frame(clip):
    with VideoReader(clip) as v:
        for i in (20, 3, 24, 0, 13, 12, 14):
            assert _index(v.read(i)) == i


def test_bad_files_name_the_file(tmp_path, clip):
    with pytest.raises(VideoError, match="no such video"):
        VideoReader(tmp_path / "missing.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video")
    with pytest.raises(VideoError, match="junk.mp4"):
        VideoReader(junk)
    with VideoReader(clip) as v, pytest.raises(VideoError, match="frame 25 asked for"):
        v.read(25)
