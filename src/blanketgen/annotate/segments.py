"""``OUT/segments.json``: every generated video, its original frames [start, end), why it
ended, what quality control did, and the configuration it was made with
(BlanketGenConfig.canonical: what the config hash covers) and its output version."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from blanketgen.annotate.people import FormatError, read_json
from blanketgen.atomic import write_json_atomic


@dataclass(frozen=True)
class SegmentSummary:
    """One generated video (``frames`` = 0: no frame was kept, ``reason`` says why)."""

    split: str
    sequence: str
    person_id: int
    video: str
    start: int
    end: int
    frames: int
    reason: str
    frames_skipped_after: int  # frames before the next segment starts (the seed's stride)
    projected_vertices: int
    max_penetration_mm: float
    task_id: str
    camera_interpolated: int
    coverage: dict | None  # {"mean", "min", "max"} of the subject's blanket coverage
    # The solver's raw contact before projection, per collider (person_<q>, bed): vertex-frames
    # inside, p50 / p95 / max depth (mm), the depth histogram (simulate.contact).
    penetration: dict = field(default_factory=dict)
    inside_after_projection: int = 0  # vertex-frames still inside a body or the bed as written
    covered: list[int] = field(default_factory=list)  # subjects under a blanket (person_id -1: --cover all)
    reasons: dict = field(default_factory=dict)  # per covered subject: why its blanket's video ended
    # Vertex-frames of the surface the renderer draws (the blanket subdivided at
    # render.subdivision_levels) inside a body or the bed, after projection.
    inside_rendered: int = 0

    @property
    def subject_frames(self) -> int:
        """Frames times the subjects covered in them (what the report counts)."""
        return self.frames * max(1, len(self.covered))


@dataclass(frozen=True)
class SegmentsFile:
    segments: list[SegmentSummary]
    pw3d_root: str | None
    config: dict
    config_hash: str
    output_version: int  # config.OUTPUT_VERSION of the code that made the folder


def write(path: Path, doc: SegmentsFile) -> None:
    write_json_atomic(path, {"segments": [asdict(s) for s in doc.segments], "pw3d_root": doc.pw3d_root,
                             "config": doc.config, "config_hash": doc.config_hash, "output_version": doc.output_version})


def read(path: Path) -> SegmentsFile:
    data = read_json(path)
    names = {f.name for f in fields(SegmentSummary)}
    try:
        segs = [SegmentSummary(**{k: v for k, v in s.items() if k in names}) for s in data["segments"]]  # type: ignore[index]
        return SegmentsFile(segs, data.get("pw3d_root"), data["config"], data["config_hash"],  # type: ignore[attr-defined,index]
                            data.get("output_version", 1))  # type: ignore[attr-defined]  # none: version 1
    except (KeyError, TypeError, AttributeError) as err:
        raise FormatError(f"{path}: not a BlanketGen segments.json ({err})") from None
