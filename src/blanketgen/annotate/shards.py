"""webdataset tar shards for training at scale: one sample per annotated person.

A sample is the person's full image and both of its annotations, as the split's jsons have
them: ``jpg`` (the image file's bytes), ``hybrik.json`` ({"image", "annotation"} of the
HybrIK json, the 3D trainer's view), ``coco.json`` (the same from the COCO keypoints json)
and ``meta.json`` (kind ``augmented`` or ``original``, video, person, source frames). Its
key, ``<video>_<frame>_p<person>`` (``_original`` appended for an original), has no dots
(webdataset splits a member's name at the first dot). A clip sample (``clip_length`` T)
holds ``000.jpg``... and lists of T entries in both jsons, keyed ``..._t<T>``; mixes and
clips are ``annotate.mixes``. Shards are ``<split>-000000.tar``, ``shard_size`` samples each,
written in a hidden folder and moved into place when the split is complete (the earlier
ones moved aside first and put back if the move fails), so a failed export never leaves a
short split behind; each split is replaced whole, on its own.
"""

from __future__ import annotations

import io
import os
import re
import shutil
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from PIL import Image

from blanketgen.annotate import segments
from blanketgen.annotate.mixes import ORIGINAL, clips, interleave, original_coco, original_hybrik
from blanketgen.annotate.people import FormatError, each_annotation, read_coco_like
from blanketgen.datasets.originals import (
    OriginalsError,
    has_originals,
    original_location,
    read_original_frame,
    split_of,
)
from blanketgen.datasets.pw3d import IMAGE_ERRORS

SHARD_PATTERN = "{split}-%06d.tar"


@dataclass(frozen=True)
class ShardSource:
    """What a split's shards are built from: an augmented root and the split; the mix
    (``mix_original`` originals per augmented sample, drawn by ``seed``, read under
    ``originals`` or else the root segments.json records) and ``clip_length``."""

    out: Path
    split: str
    shard_size: int = 1000
    mix_original: float = 0.0
    clip_length: int | None = None
    seed: int = 0
    originals: Path | None = None


@dataclass
class Shards:
    """A split's samples (an iterator: images are read as they are written) and shard size."""

    samples: Iterable[dict]
    shard_size: int


@dataclass(frozen=True)
class _Person:
    """One annotated person of the split: both jsons' image and annotation."""

    image: dict
    annotation: dict
    hyb_image: dict
    hyb_annotation: dict

    @property
    def track(self) -> tuple[str, int, int]:
        im = self.image
        return im.get("video", "v"), int(self.annotation.get("person_id", 0)), int(im.get("source_frame", im["id"]))


def _key(video: str, frame: int, person: int) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", f"{video}_{frame:05d}_p{person}")


def _people(out: Path, split: str) -> list[_Person]:
    hyb_path, coco_path = out / "json" / f"3DPW_{split}.json", out / "json" / f"coco_keypoints_{split}.json"
    for p in (hyb_path, coco_path):
        if not p.exists():
            raise FormatError(f"{p}: no such file (is {out} a BlanketGen output with a '{split}' split?)")
    hyb, cc = read_coco_like(hyb_path, "HybrIK 3DPW"), read_coco_like(coco_path, "COCO keypoints")
    hyb_images = {im["id"]: im for im in hyb["images"]}
    people = []
    for n, _k, im, a in each_annotation(cc["images"], cc["annotations"], coco_path):
        h = a.get("hybrik_annotation_id")
        if h is None or not 0 <= h < len(hyb["annotations"]):
            raise FormatError(
                f"{coco_path}: annotation {a.get('id', n)} names no HybrIK annotation (hybrik_annotation_id)"
            )
        ha = hyb["annotations"][h]
        people.append(_Person(im, a, hyb_images[ha["image_id"]], ha))
    return people


def _read(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except OSError as err:
        raise FormatError(f"{path}: cannot read the {what} ({err})") from None


class _Originals:
    """The blanket-free frames (datasets.originals: ``ROOT/imageFiles/<source sequence>/
    image_%05d.jpg``, or a Fit3D video's frame), at the augmented frame's size (resized, or
    decoded from a video, then JPEG-encoded at the output's quality, when not the file's bytes)."""

    def __init__(self, out: Path, given: Path | None) -> None:
        seg = out / "segments.json"
        doc = segments.read(seg) if seg.exists() else None
        root = given if given is not None else (Path(doc.pw3d_root) if doc and doc.pw3d_root else None)
        if root is None:
            raise FormatError(f"{seg} records no input root (pw3d_root); pass --originals, the root of the frames")
        if not has_originals(root):
            raise FormatError(f"{root}: no imageFiles/ folder nor Fit3D videos (the original frames); pass --originals")
        self.root = root
        self.quality = int(((doc.config if doc else {}).get("output") or {}).get("jpeg_quality") or 95)

    def frame(self, p: _Person) -> bytes:
        im, what = p.image, f"original frame of annotation {p.annotation.get('id')}"
        if "source_sequence" not in im or "source_frame" not in im:
            raise FormatError(
                f"image {im.get('id')} ({im.get('file_name')}) has no source_sequence/source_frame: {what}"
            )
        where = (split_of(im), str(im["source_sequence"]), int(im["source_frame"]))
        size = (int(im["width"]), int(im["height"]))
        buf = io.BytesIO()
        try:
            path, index = original_location(self.root, *where)
            if index is not None:  # a video's frame: decoded, then encoded as the augmented frames are
                img = Image.fromarray(read_original_frame(self.root, *where))
                img = img.resize(size, Image.Resampling.LANCZOS) if img.size != size else img
                img.save(buf, "JPEG", quality=self.quality)
                return buf.getvalue()
        except OriginalsError as err:
            raise FormatError(f"{err}: {what}") from None
        data = _read(path, what)
        try:
            with Image.open(io.BytesIO(data)) as img:
                if img.size == size:
                    return data
                img.convert("RGB").resize(size, Image.Resampling.LANCZOS).save(buf, "JPEG", quality=self.quality)
        except IMAGE_ERRORS as err:
            raise FormatError(f"{path}: cannot decode the {what} ({err})") from None
        return buf.getvalue()


def samples(src: ShardSource) -> Shards:
    out = Path(src.out)
    people = _people(out, src.split)
    units = (
        [[i] for i in range(len(people))]
        if src.clip_length is None
        else clips([p.track for p in people], src.clip_length)
    )
    order = interleave(len(units), src.mix_original, src.seed)
    originals = _Originals(out, src.originals) if any(kind == ORIGINAL for _, kind in order) else None

    def one(p: _Person, kind: str) -> tuple[bytes, dict, dict]:
        if kind == ORIGINAL:
            assert originals is not None
            him, ha = original_hybrik(p.hyb_image, p.hyb_annotation)
            return (
                originals.frame(p),
                {"image": him, "annotation": ha},
                {"image": p.image, "annotation": original_coco(p.annotation)},
            )
        image = out / "imageFiles" / p.image["file_name"]
        data = _read(image, f"image of annotation {p.annotation.get('id')}")
        return (
            data,
            {"image": p.hyb_image, "annotation": p.hyb_annotation},
            {"image": p.image, "annotation": p.annotation},
        )

    def gen() -> Iterator[dict]:
        for u, kind in order:
            frames = [people[i] for i in units[u]]
            video, person, first = frames[0].track
            key = _key(video, first, person) + ("_original" if kind == ORIGINAL else "")
            meta = {
                "kind": kind,
                "video": video,
                "person_id": person,
                "source_sequence": frames[0].image.get("source_sequence"),
                "source_frames": [p.track[2] for p in frames],
            }
            got = [one(p, kind) for p in frames]
            if src.clip_length is None:
                ((data, hyb, cc),) = got
                yield {"__key__": key, "jpg": data, "hybrik.json": hyb, "coco.json": cc, "meta.json": meta}
                continue
            sample: dict = {"__key__": key + f"_t{src.clip_length}", "meta.json": meta}
            sample.update({f"{t:03d}.jpg": g[0] for t, g in enumerate(got)})
            sample["hybrik.json"], sample["coco.json"] = [g[1] for g in got], [g[2] for g in got]
            yield sample

    return Shards(gen(), src.shard_size)


def write(prefix: Path, doc: Shards) -> int:
    """Shards ``<prefix>-000000.tar``... (prefix = SHARDS/<split>) -> samples written. The
    earlier shards are replaced only once every new one is written: they are moved aside,
    the new ones moved in, and put back if that fails. A split without samples writes
    nothing and leaves the earlier shards."""
    import webdataset as wds

    prefix = Path(prefix)
    tmp, aside = prefix.parent / f".{prefix.name}.partial", prefix.parent / f".{prefix.name}.previous"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    count = 0
    try:
        with wds.ShardWriter(
            str(tmp / SHARD_PATTERN.format(split=prefix.name)), maxcount=doc.shard_size, verbose=0
        ) as sink:
            for s in doc.samples:
                sink.write(s)
                count += 1
        if count:
            _swap(prefix, sorted(tmp.iterdir()), aside)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return count


def _swap(prefix: Path, new: list[Path], aside: Path) -> None:
    shutil.rmtree(aside, ignore_errors=True)
    aside.mkdir()
    old = shard_files(prefix)
    for f in old:
        os.replace(f, aside / f.name)
    try:
        for f in new:
            os.replace(f, prefix.parent / f.name)
    except OSError:
        for f in shard_files(prefix):
            f.unlink()
        for f in old:
            os.replace(aside / f.name, f)
        raise
    shutil.rmtree(aside)


def shard_files(prefix: Path) -> list[Path]:
    prefix = Path(prefix)
    return sorted(prefix.parent.glob(f"{prefix.name}-[0-9][0-9][0-9][0-9][0-9][0-9].tar"))


def read(prefix: Path) -> list[dict]:
    """Every sample of a split's shards, through webdataset itself: jsons parsed, the image
    as its bytes."""
    import webdataset as wds

    urls = [str(p) for p in shard_files(prefix)]
    if not urls:
        raise FormatError(f"{prefix}-*.tar: no shards")
    ds = wds.WebDataset(urls, shardshuffle=False, empty_check=False).decode()
    return [{k: v for k, v in s.items() if not k.startswith("__") or k == "__key__"} for s in ds]
