"""A segment's end: every view's video renamed into place and its record written to the
manifest (the first view's under the segment's id, the others' under ``<id>:v<k>``, all
under the chain's sequence, so that a changed input forgets them together)."""

from __future__ import annotations

import logging
import os
import shutil
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from blanketgen.annotate.segments import SegmentSummary
from blanketgen.runner.manifest import Manifest
from blanketgen.runner.output import layers_dir, video_dir, video_name
from blanketgen.runner.plan import Chain
from blanketgen.runner.tasks import SegmentRef, SimResult
from blanketgen.simulate.segments import EndReason

log = logging.getLogger(__name__)


def finish_segment(
    out: Path,
    manifest: Manifest,
    chain: Chain,
    ref: SegmentRef,
    sim: SimResult,
    after: int,
    frames: list[int],
    chunk_files: dict[tuple[int, int], str],
    partial: Callable[[SegmentRef, int], Path],
) -> None:
    """``frames``: per view, how many frames from ``ref.start`` it shows; ``after``: where the
    chain's next segment starts; ``chunk_files`` by (view, first frame)."""
    end = sim.outcome.end
    for v, seq in enumerate(chain.view_names):
        name = video_name(seq, chain.subject, ref.start)
        final = video_dir(out, chain.split, seq, chain.subject, ref.start)
        m = frames[v]
        if m:
            layers = layers_dir(partial(ref, v))
            if layers.exists():  # output.layers; before the frames, whose folder marks the video finished
                _move(layers, layers_dir(final))
            _move(partial(ref, v), final)
        outcome = sim.outcome
        if sim.views and sim.views[v][0] != end:  # this camera stopped seeing the blanket over the subject
            outcome = replace(outcome, end=sim.views[v][0], reason=EndReason(sim.views[v][1]))
        record = SegmentSummary(
            split=chain.split,
            sequence=seq,
            person_id=chain.subject,
            video=name,
            start=ref.start,
            frames=m,
            frames_skipped_after=after - (ref.start + m),
            task_id=ref.id,
            outcome=outcome,
            chunks=tuple(chunk_files[k] for k in sorted(chunk_files) if k[0] == v),
        )
        manifest.done(
            ref.id if v == 0 else f"{ref.id}:v{v}",
            "segment",
            chain.split,
            chain.seq,
            chain.subject,
            ref.start,
            record.as_dict(),
            chain.digest,
        )
        if m:
            log.info("%s: frames %d-%d (%s)", name, ref.start, ref.start + m - 1, outcome.reason)


def _move(partial: Path, final: Path) -> None:
    """A finished video's folder into place, replacing what an earlier run left there."""
    if final.exists():
        shutil.rmtree(final)
    os.replace(partial, final)
