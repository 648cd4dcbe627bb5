"""Every file BlanketGen writes, by name: where it goes, how it is built, and its writer
and reader. ``stage`` says who writes it: ``run`` files are assembled by the runner from
the finished work (it iterates those), ``baseline`` files by ``blanketgen baseline`` (a
model's COCO results), ``export`` files by ``blanketgen export`` (webdataset shards). A new
output format is a ``blanketgen.formats`` entry point naming its Format, and the round-trip
test covers it.

Per-split formats are built from the split's frame records in frame order. Ids are given
the same way in both jsons (images numbered from 0, HybrIK annotations from 0 and COCO's
from 1, as COCOeval reads id 0 as unmatched), so a COCO annotation names the HybrIK
annotation it was made with (``hybrik_annotation_id``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from blanketgen.annotate import coco, coco_results, hybrik, report, segments, shards
from blanketgen.annotate.people import FormatError, LabelledPerson, read_coco_like
from blanketgen.annotate.records import FrameRecord
from blanketgen.plugins import allowed, load, registered


@dataclass(frozen=True)
class RunDocs:
    """What the run-level files are built from."""

    segments: segments.SegmentsFile
    stats: list[report.SubjectStats]


@dataclass(frozen=True)
class Format:
    name: str
    path: str  # relative to OUT; "{split}" is replaced for per-split formats
    per_split: bool
    build: Callable[[Any], Any]  # run: list[FrameRecord] (per split) or RunDocs -> document
    write: Callable[[Path, Any], object]
    read: Callable[[Path], Any]
    stage: str = "run"  # run (assembled by the runner), baseline or export

    def file(self, out: Path, split: str = "") -> Path:
        return Path(out) / self.path.format(split=split)


def _hybrik(frames: list[FrameRecord]) -> hybrik.HybrikJson:
    doc = hybrik.HybrikJson()
    approximated: set[str] = set()
    for rec in frames:
        doc.add_record(rec.image, rec.hybrik)
        approximated.update(rec.approximated)
    doc.info = {
        "description": "BlanketGen: blanket-occluded frames; label fields beside HybrIK's own",
        "approximated_fields": sorted(approximated),
    }
    return doc


def _coco(frames: list[FrameRecord]) -> coco.CocoKeypointsJson:
    doc = coco.CocoKeypointsJson()
    first = 0  # the HybrIK json's id of the frame's first annotation
    for image_id, rec in enumerate(frames):
        im = rec.image
        doc.add_image(
            image_id,
            f"{im['sequence']}/{im['file_name']}",
            im["width"],
            im["height"],
            source_sequence=im["source_sequence"],
            source_frame=im["source_frame"],
            video=im["video"],
            **({"protocol": im["protocol"]} if "protocol" in im else {}),
        )
        for k, ann in enumerate(rec.coco):
            doc.add_annotation(image_id, {**ann, "hybrik_annotation_id": first + k})
        first += len(rec.hybrik)
    return doc


HYBRIK = Format("hybrik", "json/3DPW_{split}.json", True, _hybrik, hybrik.write, hybrik.read)
COCO_KEYPOINTS = Format("coco_keypoints", "json/coco_keypoints_{split}.json", True, _coco, coco.write, coco.read)
SEGMENTS = Format("segments", "segments.json", False, lambda run: run.segments, segments.write, segments.read)
REPORT = Format(
    "report",
    "report.json",
    False,
    lambda run: report.build_report(run.stats, run.segments.segments),
    report.write,
    report.read,
)
# {split} is "<augmented|original>_<split>": the model on our frames and on the originals.
COCO_RESULTS = Format(
    "coco_results", "coco_results_{split}.json", True, list, coco_results.write, coco_results.read, stage="baseline"
)
# {split} is the split; the writer numbers the shards (shards.SHARD_PATTERN).
WEBDATASET = Format("webdataset", "{split}", True, shards.samples, shards.write, shards.read, stage="export")


class _Formats(Mapping[str, Format]):
    """The ``blanketgen.formats`` entry points (blanketgen.plugins) by name, in name order,
    each loaded when first asked for."""

    def __init__(self) -> None:
        self._loaded: dict[str, Format] = {}

    def __getitem__(self, name: str) -> Format:
        if name not in registered("formats"):
            raise KeyError(f"output format {name!r}: allowed {allowed('formats')}")
        if name not in self._loaded:
            self._loaded[name] = load("formats", name, f"output format {name!r}")
        return self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(registered("formats")))

    def __len__(self) -> int:
        return len(registered("formats"))


FORMATS: Mapping[str, Format] = _Formats()


def read_people(path: Path) -> tuple[str, list[LabelledPerson]]:
    """Either json of ours (or HybrIK's own 3DPW json) -> ("3d" | "2d", its people)."""
    data = read_coco_like(path, "BlanketGen annotation")
    anns = data["annotations"]
    if not anns:
        raise FormatError(f"{path}: no annotations")
    if hybrik.is_hybrik_annotation(anns[0]):
        return "3d", hybrik.people(hybrik.HybrikJson(data["images"], anns), path)
    return "2d", coco.people(coco.CocoKeypointsJson(data["images"], anns), path)
