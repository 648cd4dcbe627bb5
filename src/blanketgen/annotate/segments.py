"""``OUT/segments.json``: every generated video, its original frames [start, end), why it
ended, what quality control did, and the configuration it was made with
(BlanketGenConfig.canonical: what the config hash covers) and its output version."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from blanketgen.annotate.people import FormatError, read_json
from blanketgen.atomic import write_json_atomic
from blanketgen.simulate.segments import EndReason


@dataclass(frozen=True)
class SegmentOutcome:
    """How simulating one segment ended and what quality control did to it, in the units
    every json writes: made by the simulation, kept in the manifest, written to segments.json."""

    end: int  # the first original frame not kept
    reason: EndReason
    projected_vertices: int  # vertex-frames moved out of a body or the bed
    max_penetration_mm: float  # the deepest raw contact kept, mm to 0.01
    # The solver's raw contact before projection, per collider (person_<q>, bed): vertex-frames
    # inside, p50 / p95 / max depth (mm), the depth histogram (simulate.contact).
    penetration: dict
    inside_after_projection: int  # vertex-frames still inside a body or the bed as written
    covered: tuple[int, ...]  # subjects under a blanket (one, or all with --cover all)
    reasons: dict[str, EndReason]  # per covered subject (str(person_id)): why its blanket's video ended
    # Vertex-frames of the surface the renderer draws (the blanket subdivided at
    # render.subdivision_levels) inside a body or the bed, after projection.
    inside_rendered: int

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SegmentOutcome:
        """The record from ``dataclasses.asdict``'s form (read back from json)."""
        return cls(
            **{
                **data,
                "reason": EndReason(data["reason"]),
                "covered": tuple(data["covered"]),
                "reasons": {k: EndReason(v) for k, v in data["reasons"].items()},
            }
        )


@dataclass(frozen=True)
class SegmentSummary:
    """One generated video (``frames`` = 0: no frame was kept, ``outcome.reason`` says why).
    The manifest keeps it with ``chunks``; the assembly adds what its frames say."""

    split: str
    sequence: str
    person_id: int
    video: str
    start: int
    frames: int
    frames_skipped_after: int  # frames before the next segment starts (the dissertation's stride)
    task_id: str
    outcome: SegmentOutcome
    chunks: tuple[str, ...] = ()  # its frames' chunk files under OUT (the manifest's, not written)
    camera_interpolated: int = 0
    coverage: dict | None = None  # {"mean", "min", "max"} of the subject's blanket coverage

    @property
    def end(self) -> int:
        return self.outcome.end

    @property
    def reason(self) -> EndReason:
        return self.outcome.reason

    @property
    def covered(self) -> tuple[int, ...]:
        return self.outcome.covered

    @property
    def subject_frames(self) -> int:
        """Frames times the subjects covered in them (what the report counts)."""
        return self.frames * max(1, len(self.covered))

    def as_dict(self) -> dict[str, Any]:
        """The manifest's form (``from_dict`` reads it back)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SegmentSummary:
        return cls(**{**data, "outcome": SegmentOutcome.from_dict(data["outcome"]), "chunks": tuple(data["chunks"])})


# segments.json's entry: the summary and its outcome in one flat object, in this order.
_ENTRY = (
    "split",
    "sequence",
    "person_id",
    "video",
    "start",
    "end",
    "frames",
    "reason",
    "frames_skipped_after",
    "projected_vertices",
    "max_penetration_mm",
    "task_id",
    "camera_interpolated",
    "coverage",
    "penetration",
    "inside_after_projection",
    "covered",
    "reasons",
    "inside_rendered",
)
_OUTCOME = frozenset(SegmentOutcome.__dataclass_fields__)


def _entry(seg: SegmentSummary) -> dict[str, Any]:
    flat = {**asdict(seg), **asdict(seg.outcome)}
    return {k: flat[k] for k in _ENTRY}


def _from_entry(data: dict[str, Any]) -> SegmentSummary:
    outcome = SegmentOutcome.from_dict({k: v for k, v in data.items() if k in _OUTCOME})
    own = {k: v for k, v in data.items() if k in _ENTRY and k not in _OUTCOME}
    return SegmentSummary(**own, outcome=outcome)


@dataclass(frozen=True)
class SegmentsFile:
    segments: list[SegmentSummary]
    pw3d_root: str | None
    config: dict
    config_hash: str
    output_version: int  # config.OUTPUT_VERSION of the code that made the folder


def write(path: Path, doc: SegmentsFile) -> None:
    write_json_atomic(
        path,
        {
            "segments": [_entry(s) for s in doc.segments],
            "pw3d_root": doc.pw3d_root,
            "config": doc.config,
            "config_hash": doc.config_hash,
            "output_version": doc.output_version,
        },
    )


def read(path: Path) -> SegmentsFile:
    data: Any = read_json(path)
    try:
        segs = [_from_entry(s) for s in data["segments"]]
        # A file without output_version was written under version 1.
        return SegmentsFile(
            segs, data.get("pw3d_root"), data["config"], data["config_hash"], data.get("output_version", 1)
        )
    except (KeyError, TypeError, AttributeError, ValueError) as err:
        raise FormatError(f"{path}: not a BlanketGen segments.json ({err})") from None
