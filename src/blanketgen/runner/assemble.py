"""The output files from the manifest's finished segments, through the format registry
(annotate.formats). Run after every run, also a failed or interrupted one, so the jsons
list exactly the finished videos."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from blanketgen.annotate.formats import FORMATS, RunDocs
from blanketgen.annotate.records import FrameRecord, read_chunk
from blanketgen.annotate.report import SubjectStats
from blanketgen.annotate.segments import SegmentsFile, SegmentSummary
from blanketgen.runner.manifest import Manifest


def _summary(rec: SegmentSummary, frames: list[FrameRecord]) -> SegmentSummary:
    """The manifest's record with what its frames say (camera interpolation, coverage)."""
    cov = [r.coverage for r in frames if r.coverage is not None]
    interpolated = sum(int(r.image.get("camera_interpolated", False)) for r in frames)
    return replace(
        rec,
        camera_interpolated=interpolated,
        coverage={"mean": float(np.mean(cov)), "min": min(cov), "max": max(cov)} if cov else None,
    )


def assemble(
    out: Path, manifest: Manifest, stats: list[SubjectStats], splits: list[str], config: dict, config_hash: str
) -> dict[str, Any]:
    """Writes every registered format; returns the run-level documents by format name."""
    frames: dict[str, list[FrameRecord]] = {s: [] for s in splits}
    summaries = []
    for row in manifest.segments():
        rec = SegmentSummary.from_dict(row)
        seg_frames = [r for chunk in rec.chunks for r in read_chunk(out / chunk)]
        frames.setdefault(rec.split, []).extend(seg_frames)
        summaries.append(_summary(rec, seg_frames))
    run = RunDocs(
        SegmentsFile(summaries, manifest.get_meta("pw3d_root"), config, config_hash, config["output_version"]), stats
    )
    docs = {}
    for fmt in FORMATS.values():
        if fmt.stage != "run":
            continue
        if fmt.per_split:
            for split in sorted(frames):
                fmt.write(fmt.file(out, split), fmt.build(frames[split]))
        else:
            docs[fmt.name] = fmt.build(run)
            fmt.write(fmt.file(out), docs[fmt.name])
    return docs
