"""The scenes of a finished augmentation, rebuilt: for tools that derive more frames from
its segments (``synth``'s depth camera) without reaching into the runner's workings."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from blanketgen.annotate.formats import FORMATS
from blanketgen.body.base import BodyModel
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.context import build_context
from blanketgen.runner.scene import SegmentScene, segment_scene
from blanketgen.runner.worker import work_dir


@dataclass(frozen=True)
class WrittenSegment:
    """One segment with frames in the output: its ``segments.json`` entry, its scene (the
    frame pinned at the subject's pelvis, as simulated) and the blanket it wrote, (F, V, 3)."""

    segment: Any
    scene: SegmentScene
    blanket: np.ndarray


def written_segments(cfg: BlanketGenConfig, body: BodyModel, source: Path, out: Path) -> Iterator[WrittenSegment]:
    """Every segment of the augmented root ``out`` (made from the 3DPW root ``source``) that
    wrote frames, its scene rebuilt exactly as the workers built it."""
    for s in FORMATS["segments"].read(FORMATS["segments"].file(out)).segments:
        if not s.frames:
            continue
        ctx = build_context(cfg, body, source / "sequenceFiles" / s.split / f"{s.sequence}.pkl", s.split, source)
        yield WrittenSegment(
            s, segment_scene(ctx, cfg, s.person_id, s.start, ctx.n), np.load(work_dir(out, s.task_id) / "blanket.npy")
        )
