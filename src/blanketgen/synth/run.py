"""``blanketgen synth``: synthetic BlanketSet recordings, end to end.

1. The recordings (synth.recordings: a plan, or balanced combinations), their participants
   sampled (synth.subjects).
2. ``DIR/source``: each recording's twin without a blanket, a 3DPW root (synth.source).
3. ``DIR/augmented``: the runner (tasks, resume, workers, Ray) adds each recording's blanket
   at its initial position with its preset's cloth and colour; recordings with BIP ``off``
   have no blanket and stay in the twin only.
4. ``DIR/augmented/depth``: the depth camera's 16-bit depth (mm) and IR-like frames
   (synth.depth).
5. ``DIR/recordings.json``: every recording's protocol metadata and participant;
   ``DIR/contact_sheet.png``: one frame per recording.

A blanketed recording whose cloth quality control cut short keeps fewer frames than its
twin: the result's ``short`` names each one, its frames kept and why it ended, for the
run's report.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from blanketgen.atomic import write_json_atomic
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.progress import RunProgress
from blanketgen.synth.recordings import SynthRecording

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Preset:
    timings: int
    bpm: tuple[int, int]
    size: tuple[int, int]
    overrides: dict


# --preset demo: few timings, small frames, a coarser blanket, short settling.
DEMO = Preset(2, (110, 120), (256, 144), {"cloth.grid_quads": 30, "schedule.settle_frames": 12})


@dataclass
class SynthResult:
    recordings: list[SynthRecording]
    seconds: dict[str, float] = field(default_factory=dict)
    frames: int = 0
    files: list[Path] = field(default_factory=list)
    short: list[Shortfall] = field(default_factory=list)


@dataclass(frozen=True)
class Shortfall:
    """A blanketed recording that kept fewer frames than its twin has."""

    name: str
    kept: int
    frames: int
    reason: str

    def line(self) -> str:
        return f"{self.name}: {self.kept} of {self.frames} frames under the blanket, cut by {self.reason or 'unknown'}"


def shortfalls(out: Path, recordings: list[SynthRecording]) -> list[Shortfall]:
    """The blanketed recordings whose videos (DIR/augmented/segments.json) hold fewer frames
    than the twin's, with the first failing video's end reason."""
    import json

    from blanketgen.datasets.pw3d import IMAGE_NAME

    path = out / "augmented" / "segments.json"
    segs = json.loads(path.read_text()).get("segments", []) if path.exists() else []
    found = []
    for rec in recordings:
        if rec.bip == "off":
            continue
        twin = len(list((out / "source" / "imageFiles" / rec.name).glob(IMAGE_NAME.replace("{:05d}", "*"))))
        own = [s for s in segs if s["sequence"] == rec.name]
        kept = sum(int(s["frames"]) for s in own)
        if kept < twin:
            cut = [s["reason"] for s in own if s["reason"] != "end_of_valid_frames"]
            found.append(Shortfall(rec.name, kept, twin, cut[0] if cut else "no video"))
    return found


def run_synth(
    out: Path,
    recordings: list[SynthRecording],
    cfg: BlanketGenConfig,
    size: tuple[int, int],
    workers: int = 1,
    progress: RunProgress | None = None,
) -> SynthResult:
    from blanketgen.body.factory import make_body_model
    from blanketgen.render.registry import make_renderer
    from blanketgen.runner.augment import Augmenter
    from blanketgen.synth.sheet import contact_sheet
    from blanketgen.synth.source import write_recording

    out = Path(out)
    res = SynthResult(recordings)
    t = time.perf_counter()
    body = make_body_model(cfg.body_model, cfg.smpl_dir)
    renderer = make_renderer(cfg.render.backend, cfg.device)
    for k, rec in enumerate(recordings):
        log.info(
            "twin %d/%d: %s (%s, %d bpm, %d timings)",
            k + 1,
            len(recordings),
            rec.name,
            rec.metadata()["movement_name"],
            rec.bpm,
            rec.timings,
        )
        write_recording(out / "source", rec, body, cfg, size, renderer)
    res.seconds["source"] = time.perf_counter() - t
    write_json_atomic(out / "recordings.json", {r.name: r.metadata() for r in recordings})
    covered = {r.name for r in recordings if r.bip != "off"}
    t = time.perf_counter()
    if covered:
        result = Augmenter(cfg, body=body, workers=workers, progress=progress).run(
            out / "source", out / "augmented", tuple(sorted({r.split for r in recordings if r.bip != "off"})), covered
        )
        res.frames = result.frames
        res.seconds.update({f"augment {k}": v for k, v in result.times.seconds.items()})
    res.seconds["augment"] = time.perf_counter() - t
    t = time.perf_counter()
    if covered:
        from blanketgen.synth.depth import write_depth

        write_depth(out, cfg, body)
    res.seconds["depth + ir"] = time.perf_counter() - t
    t = time.perf_counter()
    res.short = shortfalls(out, recordings)
    res.files = [contact_sheet(out, recordings, out / "contact_sheet.png"), out / "recordings.json"]
    res.seconds["contact sheet"] = time.perf_counter() - t
    return res
