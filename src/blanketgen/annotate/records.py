"""What a render task hands the json writers: one record per written frame, kept in
``OUT/work/<segment id>/chunk_<first frame>.json`` until the jsons are assembled (so a
resumed run rebuilds them without rendering again)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from blanketgen.annotate.people import FormatError, read_json
from blanketgen.atomic import write_json_atomic


@dataclass(frozen=True)
class FrameRecord:
    """One written frame: its image entry and every usable subject's HybrIK and COCO
    annotation, all without ids (given when the jsons are assembled, in frame order)."""

    image: dict
    hybrik: list[dict]
    coco: list[dict]
    coverage: float | None  # the video subject's blanket coverage
    approximated: list[str] = field(default_factory=list)  # HybrIK fields only approximated in this frame


def write_chunk(path: Path, records: list[FrameRecord]) -> None:
    write_json_atomic(path, {"records": [asdict(r) for r in records]})


def read_chunk(path: Path) -> list[FrameRecord]:
    data: Any = read_json(path)
    try:
        return [
            FrameRecord(r["image"], r["hybrik"], r["coco"], r["coverage"], r.get("approximated", []))
            for r in data["records"]
        ]
    except (KeyError, TypeError) as err:
        raise FormatError(
            f"{path}: not a BlanketGen chunk file ({err}); delete OUT/work and the manifest to start over"
        ) from None
