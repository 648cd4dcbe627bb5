"""The run report: what was kept, what was dropped and why, against the seed's figures.

Counts are subject-frames: each subject of a sequence gets its own videos, so a frame of a
two-person sequence counts twice (the seed covered one subject per video, so its figures
are frames and subject-frames alike).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

# Dissertation 4.7: 134,422 frames generated, 38,023 excluded (66 failed videos: 14,332
# frames; 172 videos with frozen cameras: 23,691 frames), 96,399 kept in 1,037 videos.
SEED = {"frames_generated": 134422, "frames_kept": 96399, "videos": 1037, "excluded_failed_simulation": 14332,
        "excluded_invalid_camera": 23691}


def _summary(stats: list[dict], segments: list[dict]) -> dict:
    dropped: Counter = Counter()
    dropped["no_usable_camera"] = sum(s["no_usable_camera"] for s in stats)
    dropped["body_too_fast"] = sum(s.get("body_too_fast", 0) for s in stats)
    for seg in segments:
        if seg["frames_skipped_after"]:
            dropped[seg["reason"]] += seg["frames_skipped_after"]
    covered = [seg["coverage"]["mean"] for seg in segments if seg.get("coverage")]
    weights = [seg["frames"] for seg in segments if seg.get("coverage")]
    frames_in = sum(s["frames_in"] for s in stats)
    written = sum(seg["frames"] for seg in segments)
    return {
        "frames_in": frames_in, "frames_written": written, "kept_ratio": written / frames_in if frames_in else 0.0,
        "videos": sum(1 for seg in segments if seg["frames"]), "empty_segments": sum(1 for seg in segments if not seg["frames"]),
        "camera_interpolated": sum(seg["camera_interpolated"] for seg in segments),
        "projected_vertices": sum(seg["projected_vertices"] for seg in segments),
        "dropped": dict(sorted((k, v) for k, v in dropped.items() if v)),
        "ended_by": dict(Counter(seg["reason"] for seg in segments)),
        "coverage_mean": float(np.average(covered, weights=weights)) if covered else None,
        "coverage_range": [float(min(covered)), float(max(covered))] if covered else None,
    }


def build_report(stats: list[dict], segments: list[dict]) -> dict:
    """stats: one dict per (sequence, subject) with split, sequence, frames_in, no_usable_camera."""
    by_split: dict[str, dict] = defaultdict(lambda: {"sequences": {}})
    for split in sorted({s["split"] for s in stats}):
        st = [s for s in stats if s["split"] == split]
        sg = [s for s in segments if s["split"] == split]
        by_split[split]["totals"] = _summary(st, sg)
        for name in sorted({s["sequence"] for s in st}):
            by_split[split]["sequences"][name] = _summary([s for s in st if s["sequence"] == name],
                                                          [s for s in sg if s["sequence"] == name])
    total = _summary(stats, segments)
    seed_ratio = SEED["frames_kept"] / SEED["frames_generated"]
    return {"totals": total, "splits": dict(by_split),
            "seed": {**SEED, "kept_ratio": seed_ratio}, "kept_ratio_vs_seed": total["kept_ratio"] - seed_ratio}


def report_tables(report: dict):
    """Rich tables for the terminal: per sequence, then totals beside the seed's."""
    from rich.table import Table

    t = Table(title="BlanketGen run report (subject-frames)")
    for col in ("split", "sequence", "in", "written", "kept", "videos", "dropped (reason: frames)", "coverage"):
        t.add_column(col, justify="right" if col in ("in", "written", "kept", "videos", "coverage") else "left")

    def row(split, name, s):
        cov = "-" if s["coverage_mean"] is None else f"{100 * s['coverage_mean']:.0f} %"
        drop = ", ".join(f"{k}: {v}" for k, v in s["dropped"].items()) or "-"
        t.add_row(split, name, str(s["frames_in"]), str(s["frames_written"]), f"{100 * s['kept_ratio']:.1f} %", str(s["videos"]), drop, cov)

    for split, data in report["splits"].items():
        for name, s in data["sequences"].items():
            row(split, name, s)
        row(split, "[b]all[/b]", data["totals"])
    row("", "[b]run[/b]", report["totals"])
    seed = report["seed"]
    t.add_row("", "seed (4.7)", str(seed["frames_generated"]), str(seed["frames_kept"]), f"{100 * seed['kept_ratio']:.1f} %",
              str(seed["videos"]), f"failed sims: {seed['excluded_failed_simulation']}, frozen camera: {seed['excluded_invalid_camera']}", "-")
    return t


def load_report(out: Path) -> dict:
    import json

    path = Path(out) / "report.json"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no run report here (is {out} a BlanketGen output folder?)")
    return json.loads(path.read_text())
