"""The runner's work as typed records: tasks handed to executors and results handed back
(a finished segment, as the manifest keeps it, is annotate.segments.SegmentSummary).

Every record is a frozen dataclass of json-able fields. ``to_wire`` / ``from_wire`` are
the one serialisation, used for the process pool and Ray (a tagged dict, so a worker of
the same version rebuilds the same record) and, untagged, for the manifest's rows.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, fields
from typing import Any, ClassVar

from blanketgen.annotate.segments import SegmentOutcome

ALL = -1  # the subject of a --cover all segment: every usable subject under its own blanket


@dataclass(frozen=True)
class SegmentRef:
    """Which segment a task belongs to: one subject's video starting at ``start``, whose
    usable run of frames ends at ``run_end``; ``chain`` is its chain's index in the plan."""

    id: str
    out: str
    root: str
    pkl: str
    split: str
    subject: int
    start: int
    run_end: int
    chain: int


@dataclass(frozen=True)
class SimulateTask:
    """Simulate the segment; stream blanket chunks into ``OUT/work/<id>/``."""

    kind: ClassVar[str] = "simulate"
    segment: SegmentRef


@dataclass(frozen=True)
class SimulateBatchTask:
    """Simulate several segments together (``cloth.batch_segments``): worlds of one model
    on a backend that batches, one after the other on one that does not."""

    kind: ClassVar[str] = "simulate"
    segments: tuple[SegmentRef, ...]

    @property
    def segment(self) -> SegmentRef:
        """The first (what an error message names)."""
        return self.segments[0]


@dataclass(frozen=True)
class RenderTask:
    """Render frames [chunk[0], chunk[1]) of the segment into ``video_dir``."""

    kind: ClassVar[str] = "render"
    segment: SegmentRef
    chunk: tuple[int, int]
    video_dir: str
    view: int = 0  # which camera of the scene (runner.views); 0, the sequence's own, for most


@dataclass(frozen=True)
class SimResult:
    """A simulation's outcome, its ``seconds`` by stage, and the frames it simulated."""

    outcome: SegmentOutcome
    seconds: dict[str, float]
    simulated_frames: int
    worker: str  # host:pid that simulated it (kept in the manifest, for the logs)
    # (end, reason) per view of a scene with several cameras (runner.simulation.Simulated); () for one
    views: tuple[tuple[int, str], ...] = ()


@dataclass(frozen=True)
class SimBatchResult:
    """A SimulateBatchTask's results, in its segments' order."""

    results: tuple[SimResult, ...]


@dataclass(frozen=True)
class RenderResult:
    frames: int
    chunk_file: str  # relative to OUT
    seconds: dict[str, float]
    worker: str


Task = SimulateTask | SimulateBatchTask | RenderTask
Result = SimResult | SimBatchResult | RenderResult
_TYPES: dict[str, type] = {
    c.__name__: c
    for c in (SegmentRef, SimulateTask, SimulateBatchTask, RenderTask, SimResult, SimBatchResult, RenderResult)
}
# (record, field) -> the record type that field holds (one, or a tuple of them)
_NESTED: dict[tuple[type, str], type] = {
    (SimulateTask, "segment"): SegmentRef,
    (RenderTask, "segment"): SegmentRef,
    (SimulateBatchTask, "segments"): SegmentRef,
    (SimBatchResult, "results"): SimResult,
    (SimResult, "outcome"): SegmentOutcome,
}


def as_dict(record: Any) -> dict:
    """A record's fields as a json-able dict (the manifest's form)."""
    return asdict(record)


def from_dict(cls: type, data: dict) -> Any:
    """The record of type ``cls`` from ``as_dict``'s form; tuples and nested records rebuilt."""
    kwargs = {}
    for f in fields(cls):
        if f.name not in data and f.default is not MISSING:  # a field added since the record was kept
            continue
        value = data[f.name]
        nested = _NESTED.get((cls, f.name))
        if nested is not None and isinstance(value, list | tuple):
            value = tuple(v if isinstance(v, nested) else from_dict(nested, v) for v in value)
        elif nested is SegmentOutcome:
            value = value if isinstance(value, nested) else SegmentOutcome.from_dict(value)
        elif nested is not None:
            value = value if isinstance(value, nested) else from_dict(nested, value)
        elif isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        kwargs[f.name] = value
    return cls(**kwargs)


def to_wire(record: Any) -> dict:
    return {"type": type(record).__name__, "fields": as_dict(record)}


def from_wire(data: dict) -> Any:
    return from_dict(_TYPES[data["type"]], data["fields"])
