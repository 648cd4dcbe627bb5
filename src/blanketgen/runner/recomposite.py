"""``blanketgen composite``: an output folder's blanket layers (output.layers) laid over the
original frames again, written under the relative paths ``augment`` writes, through the same
code (blanketgen.composite), so the frames are the same bytes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.annotate import segments
from blanketgen.annotate.people import FormatError
from blanketgen.composite import read_original, resized, write_augmented
from blanketgen.datasets.originals import OriginalsError, original_location, read_original_frame
from blanketgen.datasets.pw3d import IMAGE_ERRORS, IMAGE_NAME


class CompositeError(ValueError):
    """An output folder, layer or original frame that cannot be composited; names the file."""


@dataclass(frozen=True)
class FrameJob:
    layer: Path  # OUT/layers/<split>/<sequence>/<video>/image_%05d.png
    original: Path  # ROOT/imageFiles/<sequence>/image_%05d.jpg, or a Fit3D video (datasets.originals)
    dest: Path  # DIR/imageFiles/<split>/<sequence>/<video>/image_%05d.jpg
    where: tuple[str, str, int]  # (split, sequence, frame) of the original


def frame_jobs(out: Path, originals: Path, dest: Path) -> tuple[list[FrameJob], int]:
    """Every written frame of ``out`` (from its segments.json: a video's frames are the
    original frames [start, start + frames), named by their original index) and the JPEG
    quality it was written with."""
    path = Path(out) / "segments.json"
    if not path.exists():
        raise CompositeError(f"{path}: not found; is {out} a BlanketGen output folder?")
    try:
        doc = segments.read(path)
    except FormatError as err:
        raise CompositeError(str(err)) from None
    output = doc.config.get("output", {})
    if not output.get("layers", False):
        raise CompositeError(f"{path}: the run did not write layers (output.layers is false); nothing to composite")
    jobs = []
    for seg in doc.segments:
        rel = Path(seg.split) / seg.sequence / seg.video
        for f in range(seg.start, seg.start + seg.frames):
            name = IMAGE_NAME.format(f)
            try:
                original, _ = original_location(originals, seg.split, seg.sequence, f)
            except OriginalsError as err:
                raise CompositeError(str(err)) from None
            jobs.append(
                FrameJob(
                    Path(out) / "layers" / rel / Path(name).with_suffix(".png"),
                    original,
                    Path(dest) / "imageFiles" / rel / name,
                    (seg.split, seg.sequence, f),
                )
            )
    return jobs, int(output["jpeg_quality"])


def composite_folder(out: Path, originals: Path, dest: Path, progress: Callable[[int, int], None] | None = None) -> int:
    """Writes every frame of ``out`` under ``dest``; returns how many. Every layer and
    original is checked to exist before the first frame is written; nothing is deleted."""
    if Path(dest).resolve() == Path(originals).resolve():
        raise CompositeError(f"--out {dest} would write inside the originals' root {originals}")
    jobs, quality = frame_jobs(out, originals, dest)
    for job in jobs:
        for path, what in ((job.layer, "blanket layer"), (job.original, "original frame")):
            if not path.is_file():
                raise CompositeError(f"{path}: missing {what} of {job.dest.relative_to(dest)}")
    for k, job in enumerate(jobs):
        layer = _read_layer(job.layer)
        size = (layer.shape[1], layer.shape[0])
        try:
            if job.original.suffix == ".mp4":  # a video's frame, resampled as augment did (runner.frames)
                original = resized(read_original_frame(originals, *job.where), size)
            else:
                original = read_original(job.original, size)
        except OriginalsError as err:
            raise CompositeError(str(err)) from None
        except IMAGE_ERRORS as err:
            raise CompositeError(f"{job.original}: unreadable original frame ({type(err).__name__}: {err})") from None
        job.dest.parent.mkdir(parents=True, exist_ok=True)
        write_augmented(original, layer, job.dest, quality)
        if progress is not None:
            progress(k + 1, len(jobs))
    return len(jobs)


def _read_layer(path: Path) -> np.ndarray:
    try:
        with Image.open(path) as im:
            if im.mode != "RGBA":
                raise CompositeError(f"{path}: a blanket layer must be an RGBA PNG, this one is {im.mode}")
            return np.asarray(im)
    except IMAGE_ERRORS as err:
        raise CompositeError(f"{path}: unreadable blanket layer ({type(err).__name__}: {err})") from None
