"""Pictures a researcher can check the labels on: per frame the original, the augmented
frame, and the augmented frame with the masks and keypoints drawn; a contact sheet of a
split and an MP4 per generated video.

Colours: each person's visible mask tinted in its own colour, the blanket over them in
blue; keypoints green when visible (v = 2), red when the blanket hides them, orange when a
body does (v = 1); points outside the image (v = 0) are not drawn.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from blanketgen.annotate.coco import decode
from blanketgen.annotate.formats import FORMATS
from blanketgen.annotate.people import FormatError
from blanketgen.body.joints import COCO17, COCO_SKELETON
from blanketgen.datasets.originals import OriginalsError, read_original_frame, split_of

log = logging.getLogger(__name__)

PERSON_TINTS = ((255, 220, 0), (255, 0, 200), (0, 255, 120), (255, 128, 0))
BLANKET_TINT = (40, 120, 255)
VISIBLE_COLOR, BLANKET_COLOR, BODY_COLOR = (0, 230, 0), (255, 30, 30), (255, 150, 0)


class PreviewError(ValueError):
    """A preview that cannot be drawn: names the file or the missing split/video."""


def _load_coco(augmented: Path, split: str) -> dict:
    fmt = FORMATS["coco_keypoints"]
    path = fmt.file(augmented, split)
    if not path.exists():
        have = sorted(p.name for p in path.parent.glob(fmt.file(Path(), "*").name)) if path.parent.exists() else []
        raise PreviewError(f"{path}: no such file (this folder has: {', '.join(have) or 'no COCO jsons'})")
    try:
        doc = fmt.read(path)
    except FormatError as err:
        raise PreviewError(str(err)) from None
    return {"images": doc.images, "annotations": doc.annotations}


def _source_root(augmented: Path) -> Path | None:
    fmt = FORMATS["segments"]
    if fmt.file(augmented).exists():
        try:
            root = fmt.read(fmt.file(augmented)).pw3d_root
        except FormatError:
            return None
        if root and Path(root).exists():
            return Path(root)
    return None


def overlay(frame: np.ndarray, anns: list[dict], radius: int = 3) -> Image.Image:
    """The frame with every person's masks tinted and keypoints drawn (see module doc)."""
    img = frame.astype(np.float32)
    for a in anns:
        tint = np.array(PERSON_TINTS[a.get("person_id", 0) % len(PERSON_TINTS)], dtype=np.float32)
        for key, tint_color in (("segmentation", tint), ("blanket_segmentation", np.array(BLANKET_TINT, np.float32))):
            if a.get(key):
                m = decode(a[key])
                img[m] = 0.55 * img[m] + 0.45 * tint_color
    out = Image.fromarray(np.clip(img, 0, 255).astype(np.uint8))
    draw = ImageDraw.Draw(out)
    for a in anns:
        kp = np.asarray(a["keypoints"], dtype=np.float64).reshape(17, 3)
        blanket = set(a.get("hidden_by_blanket", []))
        for i, j in COCO_SKELETON:
            if kp[i - 1, 2] > 0 and kp[j - 1, 2] > 0:
                draw.line([tuple(kp[i - 1, :2]), tuple(kp[j - 1, :2])], fill=(200, 200, 200), width=1)
        for k, (x, y, v) in enumerate(kp):
            if v <= 0:
                continue
            color = VISIBLE_COLOR if v == 2 else BLANKET_COLOR if COCO17[k] in blanket else BODY_COLOR
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=color, outline=(0, 0, 0))
    return out


def _panel(augmented: Path, source: Path | None, im: dict, anns: list[dict]) -> np.ndarray:
    path = augmented / "imageFiles" / im["file_name"]
    try:
        after = Image.open(path).convert("RGB")
    except OSError as err:
        raise PreviewError(f"{path}: cannot read the augmented frame ({err})") from None
    tiles = []
    if source is not None:
        try:
            before = read_original_frame(source, split_of(im), str(im["source_sequence"]), int(im["source_frame"]))
            tiles.append(("original", Image.fromarray(before).resize(after.size)))
        except OriginalsError:
            pass  # the originals are not there: the panel shows the augmented frame alone
    tiles += [("BlanketGen", after), ("labels", overlay(np.asarray(after), anns))]
    canvas = Image.new("RGB", (after.width * len(tiles) + 4 * (len(tiles) - 1), after.height), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for k, (title, tile) in enumerate(tiles):
        x = k * (after.width + 4)
        canvas.paste(tile, (x, 0))
        draw.text((x + 3, 2), title, fill=(255, 255, 0))
    draw.text((3, 14), f"{im['video']} f{im['source_frame']}", fill=(255, 255, 0))
    return np.asarray(canvas)


def _write_mp4(path: Path, frames: list[np.ndarray], fps: int) -> None:
    import imageio.v2 as imageio

    h, w = frames[0].shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))  # yuv420p needs even sizes
    tmp = path.with_name(path.stem + ".partial.mp4")
    with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=8, macro_block_size=1) as wr:
        for fr in frames:
            wr.append_data(np.pad(fr, pad, mode="edge"))  # type: ignore[attr-defined]
    tmp.replace(path)


def write_preview(
    augmented: Path,
    split: str,
    out: Path | None = None,
    video: str | None = None,
    rows: int = 6,
    fps: int = 15,
    source: Path | None = None,
) -> list[Path]:
    """Contact sheet of the split (unless one video is asked for) and an MP4 per video.

    out: a folder (default ``DIR/preview``), a ``.png`` for the contact sheet (MP4s beside
    it), or with ``video`` a ``.mp4`` path. The original frames are shown when the run's
    source root (recorded in segments.json, or ``source``) is still there.
    """
    augmented = Path(augmented)
    data = _load_coco(augmented, split)
    source = Path(source) if source else _source_root(augmented)
    anns: dict[int, list[dict]] = defaultdict(list)
    for a in data["annotations"]:
        anns[a["image_id"]].append(a)
    videos: dict[str, list[dict]] = defaultdict(list)
    for im in data["images"]:
        videos[im["video"]].append(im)
    for v in videos.values():
        v.sort(key=lambda im: im["source_frame"])
    if video is not None:
        if video not in videos:
            raise PreviewError(
                f"no video '{video}' in split '{split}' (there are {len(videos)}: {', '.join(sorted(videos)[:5])}...)"
            )
        videos = {video: videos[video]}
    if not videos:
        raise PreviewError(f"{augmented}: no generated frames in split '{split}' to preview")

    out = Path(out) if out else augmented / "preview"
    sheet_path, mp4_path = None, None
    if out.suffix.lower() == ".png":
        sheet_path, folder = out, out.parent
    elif out.suffix.lower() == ".mp4":
        if video is None:
            raise PreviewError(f"--out {out}: an .mp4 path needs --video; give a folder or a .png for a whole split")
        mp4_path, folder = out, out.parent
    else:
        folder = out
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    if video is None:
        all_images = [im for v in videos.values() for im in v]
        pick = np.unique(np.linspace(0, len(all_images) - 1, min(rows, len(all_images))).round().astype(int))
        sheet = np.concatenate(
            [_panel(augmented, source, all_images[i], anns[all_images[i]["id"]]) for i in pick], axis=0
        )
        sheet_path = sheet_path or folder / f"contact_sheet_{split}.png"
        Image.fromarray(sheet).save(sheet_path)
        written.append(sheet_path)
    for name, ims in videos.items():
        path = mp4_path or folder / f"{name}.mp4"
        _write_mp4(path, [_panel(augmented, source, im, anns[im["id"]]) for im in ims], fps)
        written.append(path)
    return written
