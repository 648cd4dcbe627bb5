"""webdataset tar shards for training at scale: one sample per annotated person.

A sample is the person's full image and both of its annotations, as the split's jsons have
them: ``jpg`` (the image file's bytes), ``hybrik.json`` ({"image", "annotation"} of the
HybrIK json, the 3D trainer's view) and ``coco.json`` (the same from the COCO keypoints
json). Its key, ``<video>_<frame>_p<person>``, has no dots (webdataset splits a member's
name at the first dot). Shards are ``<split>-000000.tar``, ``shard_size`` samples each,
written in a hidden folder and moved into place when the split is complete (the earlier
ones moved aside first and put back if the move fails), so a failed export never leaves a
short split behind; each split is replaced whole, on its own.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from blanketgen.annotate.people import FormatError, each_annotation, read_coco_like

SHARD_PATTERN = "{split}-%06d.tar"


@dataclass(frozen=True)
class ShardSource:
    """What a split's shards are built from: an augmented root and the split."""

    out: Path
    split: str
    shard_size: int = 1000


@dataclass
class Shards:
    """A split's samples (an iterator: images are read as they are written) and shard size."""

    samples: Iterable[dict]
    shard_size: int


def _key(video: str, frame: int, person: int) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", f"{video}_{frame:05d}_p{person}")


def samples(src: ShardSource) -> Shards:
    out = Path(src.out)
    hyb_path, coco_path = out / "json" / f"3DPW_{src.split}.json", out / "json" / f"coco_keypoints_{src.split}.json"
    for p in (hyb_path, coco_path):
        if not p.exists():
            raise FormatError(f"{p}: no such file (is {out} a BlanketGen output with a '{src.split}' split?)")
    hyb, cc = read_coco_like(hyb_path, "HybrIK 3DPW"), read_coco_like(coco_path, "COCO keypoints")
    hyb_images = {im["id"]: im for im in hyb["images"]}

    def gen() -> Iterator[dict]:
        for n, _k, im, a in each_annotation(cc["images"], cc["annotations"], coco_path):
            h = a.get("hybrik_annotation_id")
            if h is None or not 0 <= h < len(hyb["annotations"]):
                raise FormatError(
                    f"{coco_path}: annotation {a.get('id', n)} names no HybrIK annotation (hybrik_annotation_id)"
                )
            ha = hyb["annotations"][h]
            image = out / "imageFiles" / im["file_name"]
            try:
                data = image.read_bytes()
            except OSError as err:
                raise FormatError(f"{image}: cannot read the image of annotation {a.get('id', n)} ({err})") from None
            yield {
                "__key__": _key(
                    im.get("video", "v"), int(im.get("source_frame", im["id"])), int(a.get("person_id", 0))
                ),
                "jpg": data,
                "hybrik.json": {"image": hyb_images[ha["image_id"]], "annotation": ha},
                "coco.json": {"image": im, "annotation": a},
            }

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
