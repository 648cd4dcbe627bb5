"""What runs a task, in whichever process gets it (the driver itself, a local worker
process with its own Blender, or a Ray worker).

Tasks are runner.tasks records. Simulation writes ``OUT/work/<id>/blanket.npy``; a render
task writes its frames into ``<video>.partial/`` and its labels to
``OUT/work/<id>/chunk_<k>.json``, each file under a temporary name renamed when complete.
The driver records the result in the manifest.
"""

from __future__ import annotations

import json
import os
import socket
from collections import OrderedDict
from pathlib import Path

import numpy as np

from blanketgen.annotate.records import write_chunk
from blanketgen.atomic import save_npy_atomic
from blanketgen.body.base import BodyModel
from blanketgen.config import BlanketGenConfig
from blanketgen.render.base import Renderer
from blanketgen.runner.context import SequenceContext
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
    from_wire,
    to_wire,
)
from blanketgen.simulate.base import ClothSimulator

_CACHE_SEQUENCES = 2


def work_dir(out: Path | str, task_id: str) -> Path:
    return Path(out) / "work" / task_id


class Worker:
    """Holds what is costly to build once per process: the body model, the backends, and
    the last sequences' posed bodies."""

    def __init__(
        self,
        cfg: BlanketGenConfig,
        body: BodyModel | None = None,
        simulator: ClothSimulator | None = None,
        renderer: Renderer | None = None,
    ) -> None:
        self.cfg = cfg
        self._body, self._simulator, self._renderer = body, simulator, renderer
        self._contexts: OrderedDict[tuple[str, str], SequenceContext] = OrderedDict()
        # A batch's segments hold their own contexts while they run; keeping up to 8 of them
        # posed saves rebuilding them for the next batch of the same sequences.
        self._cache_size = max(_CACHE_SEQUENCES, min(cfg.cloth.batch_segments, 8))
        self.name = f"{socket.gethostname()}:{os.getpid()}"

    @property
    def body(self) -> BodyModel:
        if self._body is None:
            from blanketgen.body.factory import make_body_model

            self._body = make_body_model(self.cfg.body_model, self.cfg.smpl_dir)
        return self._body

    @property
    def simulator(self) -> ClothSimulator:
        if self._simulator is None:
            from blanketgen.simulate.registry import make_cloth

            self._simulator = make_cloth(self.cfg.cloth.backend, self.cfg.device)
        return self._simulator

    @property
    def renderer(self) -> Renderer:
        if self._renderer is None:
            from blanketgen.render.registry import make_renderer

            self._renderer = make_renderer(self.cfg.render.backend, self.cfg.device)
        return self._renderer

    def context(self, split: str, pkl: str, root: str) -> SequenceContext:
        from blanketgen.runner.context import build_context

        key = (split, pkl)
        if key not in self._contexts:
            self._contexts[key] = build_context(self.cfg, self.body, Path(pkl), split, Path(root))
            while len(self._contexts) > self._cache_size:
                self._contexts.popitem(last=False)
        self._contexts.move_to_end(key)
        return self._contexts[key]

    def _segment_context(self, seg: SegmentRef) -> SequenceContext:
        return self.context(seg.split, seg.pkl, seg.root)

    def run(self, task: Task) -> Result:
        if isinstance(task, SimulateTask):
            return self._simulate((task.segment,)).results[0]
        if isinstance(task, SimulateBatchTask):
            return self._simulate(task.segments)
        return self._render(task)

    def _simulate(self, refs: tuple[SegmentRef, ...]) -> SimBatchResult:
        """The segments' cloth, batched when the backend can (runner.simulation.simulate_together)."""
        from blanketgen.runner.simulation import prepare_segment, simulate_together

        def streamer(wd: Path):
            return lambda a, frames: save_npy_atomic(wd / f"blanket_{a:05d}.npy", frames)

        prepared = [
            prepare_segment(
                self._segment_context(seg),
                self.cfg,
                seg.subject,
                seg.start,
                seg.run_end,
                on_chunk=streamer(work_dir(seg.out, seg.id)),
            )
            for seg in refs
        ]
        results = []
        for seg, sim in zip(refs, simulate_together(prepared, self.simulator), strict=True):
            save_npy_atomic(work_dir(seg.out, seg.id) / "blanket.npy", sim.blanket)
            results.append(
                SimResult(
                    sim.outcome,
                    {"simulate": sim.seconds},
                    (sim.outcome.end - seg.start) + self.cfg.schedule.settle_frames,
                    self.name,
                    sim.views,
                )
            )
        return SimBatchResult(tuple(results))

    def _render(self, task: RenderTask) -> RenderResult:
        from blanketgen.runner.rendering import render_chunk

        seg = task.segment
        ctx = self._segment_context(seg)
        wd = work_dir(seg.out, seg.id)
        a, b = task.chunk
        if (wd / "blanket.npy").exists():  # the simulation has ended
            blanket = np.load(wd / "blanket.npy")
        else:  # streamed while it runs: this chunk's frames only, placed at their index
            part = np.load(wd / f"blanket_{a:05d}.npy")
            blanket = np.zeros((b,) + part.shape[1:], part.dtype)
            blanket[a:b] = part
        video_dir = Path(task.video_dir)
        video_dir.mkdir(parents=True, exist_ok=True)
        records, seconds = render_chunk(
            ctx, self.cfg, self.renderer, seg.subject, seg.start, seg.run_end, blanket, task.chunk, video_dir, task.view
        )
        path = wd / (f"chunk_{a:05d}.json" if task.view == 0 else f"chunk_v{task.view}_{a:05d}.json")
        write_chunk(path, records)
        return RenderResult(len(records), str(path.relative_to(seg.out)), seconds, self.name)


# -- process-level entry points for executors ------------------------------------------------
_WORKER: Worker | None = None


def _drop_blender_script_paths() -> None:
    """A spawned process inherits the parent's sys.path; once the parent has imported bpy,
    that holds Blender's own ``bpy/<version>/scripts/modules``, where a second ``bpy``
    package lives that cannot be imported first. Drop those: bpy adds them again."""
    import sys

    sys.path[:] = [p for p in sys.path if f"{os.sep}bpy{os.sep}" not in p]


def one_torch_thread() -> None:
    """Pose bodies on one torch thread: the body's small matrices gain nothing from more
    (docs/validation.md). It is a process-wide setting, so the process's entry point makes it (a worker process at
    its start, a command that poses bodies in the driver), never the body library."""
    try:
        import torch
    except ImportError:  # no body extra: nothing poses bodies here
        return
    torch.set_num_threads(1)


def init_process(cfg_json: str, log_dir: str | None = None, ignore_sigint: bool = True) -> None:
    """A local worker process: Ctrl-C is the driver's to handle (it stops the workers and
    keeps the manifest consistent); log records go to ``OUT/logs/worker-<pid>.log``."""
    global _WORKER
    import logging
    import signal

    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    _drop_blender_script_paths()
    one_torch_thread()
    if log_dir is not None:
        handler = logging.FileHandler(Path(log_dir) / f"worker-{os.getpid()}.log")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        logging.basicConfig(level=logging.INFO, handlers=[handler], force=True)
    _WORKER = Worker(BlanketGenConfig.model_validate(json.loads(cfg_json)))


def run_in_process(task: dict) -> dict:
    """A wire-form task in a pool process -> the wire-form result."""
    if _WORKER is None:
        raise RuntimeError("worker process not initialised")
    return to_wire(_WORKER.run(from_wire(task)))


def run_with_config(cfg_json: str, task: dict) -> dict:
    """For Ray: a task brings its config; the process keeps its Worker between tasks (Ray
    handles the worker's signals itself)."""
    _drop_blender_script_paths()
    if _WORKER is None or _WORKER.cfg != BlanketGenConfig.model_validate(json.loads(cfg_json)):
        init_process(cfg_json, ignore_sigint=False)
    return run_in_process(task)
