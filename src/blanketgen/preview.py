"""Pictures a researcher can check: before/after contact sheets and side-by-side MP4s."""

from __future__ import annotations

import json
import logging
from collections import defaultdict
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

log = logging.getLogger(__name__)


def _images_by_video(augmented: Path, split: str) -> dict[str, list[dict]]:
    path = augmented / "json" / f"3DPW_{split}.json"
    data = json.loads(path.read_text())
    videos: dict[str, list[dict]] = defaultdict(list)
    for im in data["images"]:
        videos[im["video"]].append(im)
    for v in videos.values():
        v.sort(key=lambda im: im["source_frame"])
    return dict(videos)


def _pair(source: Path, augmented: Path, im: dict) -> np.ndarray:
    after = Image.open(augmented / "imageFiles" / im["sequence"] / im["file_name"]).convert("RGB")
    before = Image.open(source / "imageFiles" / im["source_sequence"] / f"image_{im['source_frame']:05d}.jpg").convert("RGB")
    before = before.resize(after.size)
    canvas = Image.new("RGB", (after.width * 2 + 4, after.height), (255, 255, 255))
    canvas.paste(before, (0, 0))
    canvas.paste(after, (after.width + 4, 0))
    ImageDraw.Draw(canvas).text((4, 4), f"original {im['source_frame']}", fill=(255, 255, 0))
    ImageDraw.Draw(canvas).text((after.width + 8, 4), "BlanketGen", fill=(255, 255, 0))
    return np.asarray(canvas)


def write_preview(source: Path, augmented: Path, out: Path, split: str, rows: int = 4, fps: int = 15) -> list[Path]:
    """A contact sheet (rows of before | after, frames spread over the split) and one MP4 per video."""
    import imageio.v2 as imageio

    source, augmented, out = Path(source), Path(augmented), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    videos = _images_by_video(augmented, split)
    if not videos:
        raise ValueError(f"{augmented}: no generated frames in split '{split}' to preview")
    written = []
    all_images = [im for v in videos.values() for im in v]
    pick = np.unique(np.linspace(0, len(all_images) - 1, min(rows, len(all_images))).round().astype(int))
    sheet = np.concatenate([_pair(source, augmented, all_images[i]) for i in pick], axis=0)
    sheet_path = out / f"contact_sheet_{split}.png"
    Image.fromarray(sheet).save(sheet_path)
    written.append(sheet_path)
    for name, ims in videos.items():
        path = out / f"{name}.mp4"
        frames = [_pair(source, augmented, im) for im in ims]
        h, w = frames[0].shape[:2]
        pad = ((0, h % 2), (0, w % 2), (0, 0))  # yuv420p needs even sizes
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=8, macro_block_size=1) as wr:
            for fr in frames:
                wr.append_data(np.pad(fr, pad, mode="edge"))
        written.append(path)
    return written
