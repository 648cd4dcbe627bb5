"""``OUT/report.json``: what was kept, what was dropped and why, against the dissertation's figures.

Counts are subject-frames: each subject of a sequence gets its own videos, so a frame of a
two-person sequence counts twice (the dissertation covered one subject per video, so its
figures are frames and subject-frames alike).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from blanketgen.annotate.people import FormatError, read_json
from blanketgen.annotate.segments import SegmentSummary
from blanketgen.atomic import write_json_atomic
from blanketgen.simulate.contact import merge

# Dissertation 4.7: 134,422 frames generated, 38,023 excluded (66 failed videos: 14,332
# frames; 172 videos with frozen cameras: 23,691 frames), 96,399 kept in 1,037 videos.
DISSERTATION = {
    "frames_generated": 134422,
    "frames_kept": 96399,
    "videos": 1037,
    "excluded_failed_simulation": 14332,
    "excluded_invalid_camera": 23691,
}


@dataclass(frozen=True)
class SubjectStats:
    """One subject of one sequence, as planned: frames in, and those never simulated."""

    split: str
    sequence: str
    person_id: int
    frames_in: int
    no_usable_camera: int
    body_too_fast: int
    pose2d_offset_px: float | None = None  # runner.selfcheck: median distance to poses2d


def _summary(stats: list[SubjectStats], segments: list[SegmentSummary]) -> dict:
    dropped: Counter = Counter()
    dropped["no_usable_camera"] = sum(s.no_usable_camera for s in stats)
    dropped["body_too_fast"] = sum(s.body_too_fast for s in stats)
    for seg in segments:
        if seg.frames_skipped_after:
            dropped[seg.reason] += seg.frames_skipped_after * max(1, len(seg.covered))
    covered = [seg.coverage["mean"] for seg in segments if seg.coverage]
    weights = [seg.subject_frames for seg in segments if seg.coverage]
    frames_in = sum(s.frames_in for s in stats)
    offsets = [s.pose2d_offset_px for s in stats if s.pose2d_offset_px is not None]
    written = sum(seg.subject_frames for seg in segments)
    return {
        "frames_in": frames_in,
        "frames_written": written,
        "kept_ratio": written / frames_in if frames_in else 0.0,
        "videos": sum(1 for seg in segments if seg.frames),
        "empty_segments": sum(1 for seg in segments if not seg.frames),
        "camera_interpolated": sum(seg.camera_interpolated for seg in segments),
        "projected_vertices": sum(seg.outcome.projected_vertices for seg in segments),
        "dropped": dict(sorted((k, v) for k, v in dropped.items() if v)),
        "ended_by": dict(Counter(seg.reason for seg in segments)),
        "coverage_mean": float(np.average(covered, weights=weights)) if covered else None,
        "coverage_range": [float(min(covered)), float(max(covered))] if covered else None,
        "pose2d_offset_px": max(offsets) if offsets else None,  # the worst subject's median, original pixels
        "penetration": {
            name: {k: v for k, v in d.items() if k != "histogram_0.1mm"}
            for name, d in merge([seg.outcome.penetration for seg in segments]).items()
        },
        "inside_after_projection": sum(seg.outcome.inside_after_projection for seg in segments),
        "inside_rendered": sum(seg.outcome.inside_rendered for seg in segments),
    }


def build_report(stats: list[SubjectStats], segments: list[SegmentSummary]) -> dict:
    by_split: dict[str, dict] = defaultdict(lambda: {"sequences": {}})
    for split in sorted({s.split for s in stats}):
        st = [s for s in stats if s.split == split]
        sg = [s for s in segments if s.split == split]
        by_split[split]["totals"] = _summary(st, sg)
        for name in sorted({s.sequence for s in st}):
            by_split[split]["sequences"][name] = _summary(
                [s for s in st if s.sequence == name], [s for s in sg if s.sequence == name]
            )
    total = _summary(stats, segments)
    dissertation_ratio = DISSERTATION["frames_kept"] / DISSERTATION["frames_generated"]
    return {
        "totals": total,
        "splits": dict(by_split),
        "dissertation": {**DISSERTATION, "kept_ratio": dissertation_ratio},
        "kept_ratio_vs_dissertation": total["kept_ratio"] - dissertation_ratio,
    }


def write(path: Path, report: dict) -> None:
    write_json_atomic(path, report)


def read(path: Path) -> dict:
    if not Path(path).exists():
        raise FormatError(f"{path}: no run report here (is {Path(path).parent} a BlanketGen output folder?)")
    data = read_json(path)
    if not isinstance(data, dict) or "totals" not in data or "splits" not in data:
        raise FormatError(f"{path}: not a BlanketGen report.json (needs 'totals' and 'splits')")
    return data
