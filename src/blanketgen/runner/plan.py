"""Planning a run: every subject's runs of usable frames (chains), and the deterministic
task ids that let a re-run find what is finished.

A chain's segments are simulated one after another (each starts where the dissertation's restart
rule puts it after the previous one ends); different chains are independent.
"""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from blanketgen.annotate.report import SubjectStats
from blanketgen.runner.context import input_files, valid_runs
from blanketgen.runner.scene import usable as usable_frames
from blanketgen.runner.selfcheck import check_sequence
from blanketgen.runner.tasks import ALL
from blanketgen.runner.timing import StageTimes
from blanketgen.runner.worker import Worker

log = logging.getLogger(__name__)


def task_id(kind: str, split: str, seq: str, subject: int, start: int, chash: str, data: str = "") -> str:
    """Deterministic: the same segment of the same data under the same config has the same
    id in every run. ``data`` fingerprints the sequence file and the run's last frame, so a
    changed input is redone rather than resumed."""
    key = f"{kind}|{split}|{seq}|{subject}|{start}|{chash}|{data}"
    return hashlib.sha256(key.encode()).hexdigest()[:20]


def file_digest(*paths: Path) -> str:
    """The files' bytes, in order, hashed."""
    h = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class Chain:
    """One subject's run of usable frames [run_start, run_end)."""

    split: str
    seq: str
    pkl: str
    subject: int
    run_start: int
    run_end: int
    index: int  # position in the plan: how results find their chain
    digest: str  # of the sequence file
    views: tuple[str, ...] = ()  # a scene seen by several cameras: each view's sequence name (seq the first)

    @property
    def view_names(self) -> tuple[str, ...]:
        return self.views or (self.seq,)

    def sid(self, start: int, chash: str) -> str:
        return task_id("segment", self.split, self.seq, self.subject, start, chash, f"{self.digest}|{self.run_end}")


@dataclass(frozen=True)
class Plan:
    chains: list[Chain]
    stats: list[SubjectStats]


def plan_run(items: list[tuple[str, Path]], root: Path, worker: Worker, times: StageTimes) -> Plan:
    """Poses every sequence (the worker keeps the last two for the tasks that follow)."""
    chains: list[Chain] = []
    stats: list[SubjectStats] = []
    for split, pkl in items:
        t = time.perf_counter()
        ctx = worker.context(split, str(pkl), str(root))
        times.add("body", time.perf_counter() - t, ctx.n * ctx.seq.num_subjects)
        if (
            ctx.seq.scene is not None and ctx.seq.scene.bip == "off"
        ):  # a synthetic recording without a blanket: its twin is all there is
            log.info("%s: blanket initial position 'off', nothing to simulate", ctx.seq.name)
            continue
        digest = file_digest(*input_files(Path(pkl)))
        views = tuple(v.seq.name for v in ctx.views) if len(ctx.views) > 1 else ()
        offsets = check_sequence(ctx, worker.cfg.qc)
        if worker.cfg.cover == "all":  # one chain over the frames where anybody can be covered
            anyone = np.zeros(ctx.n, dtype=bool)
            for p in range(ctx.seq.num_subjects):
                anyone |= usable_frames(ctx, p)
            for a, b in valid_runs(anyone):
                chains.append(Chain(split, ctx.seq.name, str(pkl), ALL, a, b, len(chains), digest, views))
        for p in range(ctx.seq.num_subjects):
            usable, fast = ctx.tracks[p].usable, ctx.fast[p]
            if fast.any():
                log.info(
                    "%s subject %d: %d frames move faster than the cloth solver can follow; cut there",
                    ctx.seq.name,
                    p,
                    int((fast & usable).sum()),
                )
            if (~usable).any():
                log.info(
                    "%s subject %d: %d frames without a usable camera pose are not generated",
                    ctx.seq.name,
                    p,
                    int((~usable).sum()),
                )
            if worker.cfg.cover == "each":
                for a, b in valid_runs(usable_frames(ctx, p)):
                    chains.append(Chain(split, ctx.seq.name, str(pkl), p, a, b, len(chains), digest, views))
            stats += [  # one per view: each camera's frames count as its own
                SubjectStats(split, name, p, ctx.n, int((~usable).sum()), int((fast & usable).sum()), offsets[p])
                for name in views or (ctx.seq.name,)
            ]
            if offsets[p] is None and ctx.seq.subjects[p].poses2d is None:  # the dataset has none (Fit3D)
                log.info("%s subject %d: no poses2d detections; the 2D self-check was skipped", ctx.seq.name, p)
            elif offsets[p] is None:
                log.warning(
                    "%s subject %d: no confident poses2d detections; the 2D self-check was skipped", ctx.seq.name, p
                )
    return Plan(chains, stats)
