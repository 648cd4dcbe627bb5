"""Running the plan: hands tasks to an executor, streams rendering behind simulation, and
records each finished segment in the manifest.

A simulation task writes its blanket chunk by chunk (``work/<id>/blanket_<first>.npy``,
each once its frames passed quality control), and the chunk's render task is handed out
while the simulation goes on. A segment is finished when its frames are renamed from
``<video>.partial`` to ``<video>`` and the manifest says so; whatever an interrupted run
left of an unfinished segment is discarded and redone.
"""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from blanketgen.annotate.segments import SegmentSummary
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import DatasetError
from blanketgen.runner.executors import Executor
from blanketgen.runner.finish import finish_segment
from blanketgen.runner.manifest import Manifest
from blanketgen.runner.output import RunInterrupted, disk_error, layers_dir, partial_dir, video_name
from blanketgen.runner.plan import Chain
from blanketgen.runner.progress import RunProgress
from blanketgen.runner.tasks import (
    RenderResult,
    RenderTask,
    Result,
    SegmentRef,
    SimBatchResult,
    SimResult,
    SimulateBatchTask,
    SimulateTask,
    Task,
    as_dict,
    from_dict,
)
from blanketgen.runner.timing import StageTimes
from blanketgen.runner.worker import work_dir
from blanketgen.simulate.segments import EndReason, next_start

log = logging.getLogger(__name__)


@dataclass
class _Pending:
    """A segment being made: simulating (``sim`` None) or rendering its chunks."""

    ref: SegmentRef
    chain: Chain
    sim: SimResult | None = None
    chunks_left: set[tuple[int, int]] = field(default_factory=set)  # (view, first frame)
    chunk_files: dict[tuple[int, int], str] = field(default_factory=dict)
    enqueued: int = 0  # frames [0, enqueued) of the segment have a render task (the first view's, streamed)

    def frames(self, view: int) -> int:
        """The frames the view shows, once simulated: the segment's, or fewer where the
        blanket stopped covering the subject in that camera (SimResult.views)."""
        assert self.sim is not None
        end = self.sim.views[view][0] if self.sim.views else self.sim.outcome.end
        return end - self.ref.start


class Scheduler:
    def __init__(
        self,
        cfg: BlanketGenConfig,
        chash: str,
        manifest: Manifest,
        executor: Executor,
        root: Path,
        out: Path,
        times: StageTimes,
        progress: RunProgress | None,
    ) -> None:
        self.cfg, self.chash, self.manifest, self.executor = cfg, chash, manifest, executor
        self.root, self.out, self.times, self.progress = root, out, times, progress
        self.queue: list[Task] = []  # render tasks first (they free memory), then simulations
        self.pending: dict[str, _Pending] = {}
        self.skipped = 0  # segments an earlier run finished
        self.reused_simulations = 0  # simulations an earlier run finished, whose rendering it did not
        self.chains: list[Chain] = []

    def run(self, chains: list[Chain]) -> int:
        """Runs every unfinished task; returns how many segments an earlier run had finished."""
        self.chains = chains
        running: dict[object, Task] = {}
        clean = False
        try:
            for chain in chains:
                self._advance(chain, chain.run_start)
            while self.queue or running:
                self.queue.sort(key=lambda t: t.kind != "render")
                while self.queue and len(running) < self.executor.capacity:
                    task = self._take(self.executor.capacity - len(running))
                    running[self.executor.submit(task)] = task
                finished = self.executor.wait(list(running))
                for seg in self.pending.values():  # chunks a running simulation has finished
                    if seg.sim is None:
                        self._stream(seg)
                for handle in finished:
                    task = running.pop(handle)
                    self._done(task, self._result(handle, task))
            clean = True
        except KeyboardInterrupt:
            raise RunInterrupted("interrupted") from None
        finally:
            self.executor.shutdown(wait=clean)
            if not clean:  # half-rendered videos are not kept (a resume would redo them anyway)
                for seg in self.pending.values():
                    for v in range(len(seg.chain.view_names)):
                        shutil.rmtree(self._partial(seg.ref, v), ignore_errors=True)
                        shutil.rmtree(layers_dir(self._partial(seg.ref, v)), ignore_errors=True)
        return self.skipped

    def _take(self, free: int) -> Task:
        """The next task; a simulation takes queued others along, up to cloth.batch_segments
        in all, and no more than its share when ``free`` slots wait for work."""
        task = self.queue.pop(0)
        if self.cfg.cloth.batch_segments <= 1 or not isinstance(task, SimulateTask):
            return task
        queued = [t for t in self.queue if isinstance(t, SimulateTask)]
        k = min(self.cfg.cloth.batch_segments, -(-(len(queued) + 1) // max(1, free)))
        more = queued[: k - 1]
        if not more:
            return task
        for t in more:
            self.queue.remove(t)
        return SimulateBatchTask((task.segment, *(t.segment for t in more)))

    # -- walking the chains -------------------------------------------------------------
    def _next(self, chain: Chain, start: int, end: int, reason: EndReason) -> int:
        sc = self.cfg.schedule
        return min(next_start(start, end, sc.min_segment_stride, reason, sc.settle_frames), chain.run_end)

    def _advance(self, chain: Chain, start: int) -> None:
        """Walk a chain from ``start``, skipping what is finished, up to the first task to run."""
        while start < chain.run_end:
            sid = chain.sid(start, self.chash)
            done = self.manifest.get(sid)
            if done is not None:
                rec = SegmentSummary.from_dict(done)
                if not rec.frames or (self.out / "imageFiles" / chain.split / chain.seq / rec.video).exists():
                    self.skipped += 1
                    after = self._next(chain, start, rec.end, rec.reason)
                    self._tick((after - start) * len(chain.view_names), None)
                    start = after
                    continue
            seg = self._open(chain, start, sid)
            sim = self.manifest.get(sid + ":sim")
            if sim is not None and (work_dir(self.out, sid) / "blanket.npy").exists():
                result = from_dict(SimResult, sim)
                self.reused_simulations += 1
                self._simulated(seg, result)
                start = self._next(chain, start, result.outcome.end, result.outcome.reason)
                continue
            self.queue.append(SimulateTask(seg.ref))
            return

    def _open(self, chain: Chain, start: int, sid: str) -> _Pending:
        """A segment about to be made: whatever an interrupted run left of it is discarded."""
        ref = SegmentRef(
            sid, str(self.out), str(self.root), chain.pkl, chain.split, chain.subject, start, chain.run_end, chain.index
        )
        for v in range(len(chain.view_names)):
            shutil.rmtree(self._partial(ref, v), ignore_errors=True)
            shutil.rmtree(layers_dir(self._partial(ref, v)), ignore_errors=True)
        wd = work_dir(self.out, sid)
        for old in [
            *wd.glob("chunk_*.json"),
            *wd.glob("blanket_*.npy"),
        ]:  # and streamed chunks of an unfinished simulation
            old.unlink()
        seg = self.pending[sid] = _Pending(ref, chain)
        return seg

    def _partial(self, ref: SegmentRef, view: int = 0) -> Path:
        return partial_dir(self.out, ref.split, self.chains[ref.chain].view_names[view], ref.subject, ref.start)

    # -- results ------------------------------------------------------------------------
    def _result(self, handle: object, task: Task) -> Result:
        try:
            return self.executor.result(handle)
        except (DatasetError, KeyboardInterrupt):
            raise
        except OSError as err:
            raise disk_error(err, self.out) from None
        except Exception as err:  # a worker died or Blender failed: name the task, keep the rest
            log.exception("task %s failed", task)
            refs = task.segments if isinstance(task, SimulateBatchTask) else (task.segment,)
            what = ", ".join(video_name(self.chains[r.chain].seq, r.subject, r.start) for r in refs)
            what += " (simulated together)" if len(refs) > 1 else ""
            raise RunInterrupted(
                f"{task.kind} task of {what} failed ({type(err).__name__}: {err}); "
                f"details in {self.out / 'logs' / 'blanketgen.log'}"
            ) from err

    def _done(self, task: Task, res: Result) -> None:
        if isinstance(res, SimBatchResult):
            assert isinstance(task, SimulateBatchTask)
            for ref, one in zip(task.segments, res.results, strict=True):
                self._done(SimulateTask(ref), one)
            return
        ref = task.segment
        chain = self.chains[ref.chain]
        if isinstance(res, SimResult):
            self.times.add("simulate", res.seconds["simulate"], res.simulated_frames)
            self.manifest.done(
                ref.id + ":sim",
                "simulate",
                chain.split,
                chain.seq,
                chain.subject,
                ref.start,
                as_dict(res),
                chain.digest,
            )
            self._simulated(self.pending[ref.id], res)
            after = self._next(chain, ref.start, res.outcome.end, res.outcome.reason)
            self._tick((after - res.outcome.end) * len(chain.view_names), None)
            self._advance(chain, after)
            return
        assert isinstance(res, RenderResult) and isinstance(task, RenderTask)
        for stage, sec in res.seconds.items():
            self.times.add(stage, sec, res.frames)
        self._tick(res.frames, res.worker)
        seg = self.pending[ref.id]
        seg.chunks_left.discard((task.view, task.chunk[0]))
        seg.chunk_files[(task.view, task.chunk[0])] = res.chunk_file
        if seg.sim is not None and not seg.chunks_left:
            self._finish(seg)

    def _enqueue(self, seg: _Pending, a: int, b: int, view: int = 0) -> None:
        seg.chunks_left.add((view, a))
        if view == 0:
            seg.enqueued = b
        self.queue.append(RenderTask(seg.ref, (a, b), str(self._partial(seg.ref, view)), view))

    def _stream(self, seg: _Pending) -> None:
        """A simulation's chunks to render while it goes on; a scene with several views waits
        for the end, where each view learns how many of the frames it shows."""
        if len(seg.chain.view_names) > 1:
            return
        size = self.cfg.schedule.chunk_frames
        while (work_dir(self.out, seg.ref.id) / f"blanket_{seg.enqueued:05d}.npy").exists():
            self._enqueue(seg, seg.enqueued, seg.enqueued + size)

    def _simulated(self, seg: _Pending, sim: SimResult) -> None:
        """The simulation of seg ended: hand out the chunks not yet streamed."""
        seg.sim = sim
        m = sim.outcome.end - seg.ref.start
        if m == 0:
            log.warning(
                "%s subject %d: no frame kept from frame %d (%s)",
                seg.chain.seq,
                seg.chain.subject,
                seg.ref.start,
                sim.outcome.reason,
            )
        size = self.cfg.schedule.chunk_frames
        while seg.enqueued < seg.frames(0):
            self._enqueue(seg, seg.enqueued, min(seg.enqueued + size, seg.frames(0)))
        for v in range(1, len(seg.chain.view_names)):
            for a in range(0, seg.frames(v), size):
                self._enqueue(seg, a, min(a + size, seg.frames(v)), v)
        if not seg.chunks_left:
            self._finish(seg)

    def _finish(self, seg: _Pending) -> None:
        assert seg.sim is not None
        after = self._next(seg.chain, seg.ref.start, seg.sim.outcome.end, seg.sim.outcome.reason)
        finish_segment(
            self.out,
            self.manifest,
            seg.chain,
            seg.ref,
            seg.sim,
            after,
            [seg.frames(v) for v in range(len(seg.chain.view_names))],
            seg.chunk_files,
            self._partial,
        )
        del self.pending[seg.ref.id]

    def _tick(self, frames: int, worker: str | None) -> None:
        if self.progress and frames:
            self.progress.advance(frames, worker)
