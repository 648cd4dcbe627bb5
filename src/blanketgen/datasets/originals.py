"""An output's original frames, found from the input root its segments.json records: a
3DPW-layout root's image files (``imageFiles/<sequence>/image_%05d.jpg``), or a Fit3D root's
videos (sequence ``<subject>_<action>_<camera>`` of subset ``split``: frame f of
``<split>/<subject>/videos/<camera>/<action>.mp4``). The commands that read an output
(baseline, preview, export, composite) read them here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.datasets.fit3d import fit3d_paths
from blanketgen.datasets.pw3d import IMAGE_NAME
from blanketgen.video import VideoError, VideoReader


class OriginalsError(ValueError):
    """An original frame that is not where the output says: names the file (and the frame)."""


def has_originals(root: Path | str) -> bool:
    """Whether ``root`` holds original frames in a layout read here."""
    root = Path(root)
    return (root / "imageFiles").is_dir() or any(root.glob("*/*/videos"))


def split_of(image: dict) -> str:
    """The split of an output json's image entry: its HybrIK ``sequence`` (``<split>/<name>``)
    or its COCO ``file_name`` (``<split>/<name>/<video>/<frame>``)."""
    return str(image.get("sequence") or image.get("file_name", "")).split("/")[0]


def original_location(root: Path | str, split: str, sequence: str, frame: int) -> tuple[Path, int | None]:
    """(the file, the video frame in it, None for an image file) of ``sequence``'s ``frame``."""
    root = Path(root)
    if (root / "imageFiles").is_dir():
        return root / "imageFiles" / sequence / IMAGE_NAME.format(frame), None
    parts = sequence.split("_")
    if len(parts) < 3:
        raise OriginalsError(
            f"{root}: no imageFiles/ folder, and {sequence!r} is not a Fit3D <subject>_<action>_<camera>"
        )
    subject, camera, action = parts[0], parts[-1], "_".join(parts[1:-1])
    return fit3d_paths(root, split, subject, action, camera)["video"], int(frame)


_VIDEOS: dict[Path, VideoReader] = {}


def read_original_frame(root: Path | str, split: str, sequence: str, frame: int) -> np.ndarray:
    """The original frame as (H, W, 3) uint8, at its own size."""
    path, index = original_location(root, split, sequence, frame)
    if index is None:
        try:
            with Image.open(path) as im:
                return np.asarray(im.convert("RGB"))
        except FileNotFoundError:
            raise OriginalsError(f"{path}: missing original frame {frame} of {sequence}") from None
        except (OSError, ValueError) as err:
            raise OriginalsError(f"{path}: unreadable original frame ({type(err).__name__}: {err})") from None
    try:
        if path not in _VIDEOS:
            if len(_VIDEOS) >= 4:
                _VIDEOS.pop(next(iter(_VIDEOS))).close()
            _VIDEOS[path] = VideoReader(path)
        return _VIDEOS[path].read(index)
    except VideoError as err:
        raise OriginalsError(f"{err} (original frame {frame} of {sequence})") from None
