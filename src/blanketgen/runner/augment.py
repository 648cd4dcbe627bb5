"""The augmentation job: every sequence -> generated videos -> a drop-in 3DPW root.

Per subject and per run of frames with a usable camera, videos follow one another (the
dissertation's restart rule, without letting segments overlap, simulate.segments): each video is one
*segment*. A segment is simulated once (one task), then rendered in chunks of frames
(tasks that may run in parallel, on other machines). The three steps are separate
modules: ``plan`` (chains and task ids), ``schedule`` (the tasks on an executor, resume),
``assemble`` (the output files from the manifest).

Every task has an id derived from (split, sequence, subject, start frame, config hash)
and is idempotent; a re-run of the same command skips finished segments, reuses finished
simulations, and redoes the rest. The output files are rebuilt from the manifest at the
end of every run (also an interrupted one), so they never name a missing image.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

from blanketgen.annotate.reference import load_reference, reference_file
from blanketgen.annotate.segments import SegmentSummary
from blanketgen.atomic import write_json_atomic
from blanketgen.body.base import BodyModel
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import DatasetError, list_sequences
from blanketgen.render.base import Renderer
from blanketgen.runner.assemble import assemble
from blanketgen.runner.executors import check_executor, make_executor
from blanketgen.runner.manifest import Manifest
from blanketgen.runner.output import prepare_output
from blanketgen.runner.plan import Chain, plan_run
from blanketgen.runner.progress import RunProgress
from blanketgen.runner.schedule import Scheduler
from blanketgen.runner.timing import StageTimes
from blanketgen.runner.worker import Worker
from blanketgen.simulate.base import ClothSimulator

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    out: Path
    segments: list[SegmentSummary]
    times: StageTimes
    report: dict
    skipped_segments: int = 0  # finished by an earlier run
    reused_simulations: int = 0  # simulated by an earlier run, rendered by this one

    @property
    def frames(self) -> int:
        return sum(s.frames for s in self.segments)


class Augmenter:
    """Plans the tasks, hands them to an executor, records what finished, writes the outputs."""

    def __init__(
        self,
        cfg: BlanketGenConfig,
        body: BodyModel | None = None,
        simulator: ClothSimulator | None = None,
        renderer: Renderer | None = None,
        workers: int = 1,
        executor: str = "local",
        ray_address: str | None = None,
        render_gpus: float = 0.0,
        progress: RunProgress | None = None,
    ) -> None:
        check_executor(executor)
        self.cfg = cfg
        self.workers, self.executor_kind, self.ray_address, self.render_gpus = (
            workers,
            executor,
            ray_address,
            render_gpus,
        )
        if workers > 1 and not cfg.render.threads:  # share the cores between the workers' renderers
            self.cfg = cfg.with_overrides(**{"render.threads": max(1, (os.cpu_count() or 1) // workers)})
        self.worker = Worker(self.cfg, body, simulator, renderer)
        self.times = StageTimes()
        self.progress = progress
        self.chash = cfg.config_hash()

    def run(
        self,
        root: Path,
        out: Path,
        splits: tuple[str, ...],
        sequences: set[str] | None = None,
        items: list[tuple[str, Path]] | None = None,
    ) -> RunResult:
        """Augment the 3DPW root ``root``, or the (split, sequence file) ``items`` when given
        (``root`` then is the folder they came from, recorded as the input)."""
        root, out = Path(root), Path(out)
        prepare_output(out, root)
        if items is None:
            items = list_sequences(root, splits, sequences)
        if not items:
            raise DatasetError(f"{root}: no sequence files under sequenceFiles/{{{','.join(splits)}}}")
        if self.cfg.reference_json is not None:  # every split's reference file is found before any work
            for split in sorted({s for s, _ in items}):
                load_reference(reference_file(self.cfg.reference_json, split, tuple(sorted({s for s, _ in items}))))
        if self.cfg.device != "cpu":
            self.worker.renderer  # noqa: B018 - a GPU that is not there fails now, not in the first render task
        manifest = Manifest(out / "manifest.sqlite")
        try:
            manifest.check_config(self.chash, self.cfg.canonical())
            manifest.set_meta("pw3d_root", str(root.resolve()))
            plan = plan_run(items, root, self.worker, self.times)
            for c in {(c.split, c.seq, c.digest) for c in plan.chains}:
                if manifest.forget_stale(*c):
                    log.warning("%s/%s changed since the last run: its videos are made anew", c[0], c[1])
            used = sorted({split for split, _ in items})
            try:
                skipped, reused = self._schedule(plan.chains, root, out, manifest)
            finally:  # whatever stopped the run, the outputs list exactly the finished videos
                docs = assemble(out, manifest, plan.stats, used, self.cfg.canonical(), self.chash)
                write_json_atomic(
                    out / "logs" / "timing.json",
                    {"stage_seconds_per_frame": self.times.per_frame(), "stage_seconds": dict(self.times.seconds)},
                )
            return RunResult(out, docs["segments"].segments, self.times, docs["report"], skipped, reused)
        finally:
            manifest.close()

    def _schedule(self, chains: list[Chain], root: Path, out: Path, manifest: Manifest) -> tuple[int, int]:
        """(segments an earlier run finished, simulations it finished) for this run to reuse."""
        if self.progress:
            self.progress.start(sum((c.run_end - c.run_start) * len(c.view_names) for c in chains))
        (out / "logs").mkdir(exist_ok=True)
        executor = make_executor(
            self.executor_kind,
            self.cfg,
            self.worker,
            self.workers,
            self.ray_address,
            self.render_gpus,
            str(out / "logs"),
            str(out),
        )
        if self.progress:
            self.progress.executor(executor.name)
        try:
            scheduler = Scheduler(self.cfg, self.chash, manifest, executor, root, out, self.times, self.progress)
            return scheduler.run(chains), scheduler.reused_simulations
        finally:
            if self.progress:
                self.progress.stop()
