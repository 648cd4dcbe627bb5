"""What runs a task, in whichever process gets it (the driver itself, a local worker
process with its own Blender, or a Ray worker).

A task is a small dict (json-able, so it travels to any executor):
``{"kind": "simulate" | "render", "id", "out", "root", "pkl", "split", "subject",
"start", "run_end", ...}``. Simulation writes ``OUT/work/<id>/blanket.npy``; a render task
writes its frames into ``<video>.partial/`` and its labels to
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

from blanketgen.atomic import save_npy_atomic
from blanketgen.config import BlanketGenConfig

_CACHE_SEQUENCES = 2


def work_dir(out: Path, task_id: str) -> Path:
    return Path(out) / "work" / task_id


class Worker:
    """Holds what is costly to build once per process: the body model, Blender, and the
    last sequences' posed bodies."""

    def __init__(self, cfg: BlanketGenConfig, body=None, simulator=None, renderer=None) -> None:
        self.cfg = cfg
        self._body, self._simulator, self._renderer = body, simulator, renderer
        self._contexts: OrderedDict[tuple[str, str], object] = OrderedDict()
        self.name = f"{socket.gethostname()}:{os.getpid()}"

    @property
    def body(self):
        if self._body is None:
            from blanketgen.body.base import make_body_model

            self._body = make_body_model(self.cfg.body_model, self.cfg.smpl_dir)
        return self._body

    @property
    def simulator(self):
        if self._simulator is None:
            from blanketgen.blender.cloth import BlenderCloth

            self._simulator = BlenderCloth()
        return self._simulator

    @property
    def renderer(self):
        if self._renderer is None:
            from blanketgen.blender.cycles import CyclesRenderer

            self._renderer = CyclesRenderer()
        return self._renderer

    def context(self, task: dict):
        from blanketgen.runner.context import build_context

        key = (task["split"], task["pkl"])
        if key not in self._contexts:
            self._contexts[key] = build_context(self.cfg, self.body, Path(task["pkl"]), task["split"], Path(task["root"]))
            while len(self._contexts) > _CACHE_SEQUENCES:
                self._contexts.popitem(last=False)
        self._contexts.move_to_end(key)
        return self._contexts[key]

    def run(self, task: dict) -> dict:
        if task["kind"] == "simulate":
            return self._simulate(task)
        if task["kind"] == "render":
            return self._render(task)
        raise ValueError(f"unknown task kind {task['kind']!r}")

    def _simulate(self, task: dict) -> dict:
        from blanketgen.runner.segment import simulate_segment

        ctx = self.context(task)
        wd = work_dir(task["out"], task["id"])
        sim = simulate_segment(ctx, self.cfg, self.simulator, task["subject"], task["start"], task["run_end"],
                               on_chunk=lambda a, frames: save_npy_atomic(wd / f"blanket_{a:05d}.npy", frames))
        save_npy_atomic(wd / "blanket.npy", sim.blanket)
        return {"end": sim.end, "reason": sim.reason, "projected_vertices": sim.projected_vertices,
                "max_penetration_mm": round(1000 * sim.max_penetration_m, 2), "seconds": {"simulate": sim.seconds},
                "simulated_frames": (sim.end - task["start"]) + self.cfg.cloth.settle_frames, "worker": self.name}

    def _render(self, task: dict) -> dict:
        from blanketgen.annotate.hybrik import write_json_atomic
        from blanketgen.runner.segment import render_chunk

        ctx = self.context(task)
        wd = work_dir(task["out"], task["id"])
        a, b = task["chunk"]
        if (wd / "blanket.npy").exists():  # the simulation has ended
            blanket = np.load(wd / "blanket.npy")
        else:  # streamed while it runs: this chunk's frames only, placed at their index
            part = np.load(wd / f"blanket_{a:05d}.npy")
            blanket = np.zeros((b,) + part.shape[1:], part.dtype)
            blanket[a:b] = part
        video_dir = Path(task["video_dir"])
        video_dir.mkdir(parents=True, exist_ok=True)
        records, seconds = render_chunk(ctx, self.cfg, self.renderer, task["subject"], task["start"], task["run_end"], blanket,
                                        tuple(task["chunk"]), video_dir, tuple(task["color"]))
        path = work_dir(task["out"], task["id"]) / f"chunk_{task['chunk'][0]:05d}.json"
        write_json_atomic(path, {"records": records})
        return {"frames": len(records), "chunk_file": str(path.relative_to(task["out"])), "seconds": seconds,
                "coverage": [r["coverage"] for r in records], "worker": self.name}


# -- process-level entry points for executors ------------------------------------------------
_WORKER: Worker | None = None


def _drop_blender_script_paths() -> None:
    """A spawned process inherits the parent's sys.path; once the parent has imported bpy,
    that holds Blender's own ``bpy/<version>/scripts/modules``, where a second ``bpy``
    package lives that cannot be imported first. Drop those: bpy adds them again."""
    import sys

    sys.path[:] = [p for p in sys.path if f"{os.sep}bpy{os.sep}" not in p]


def init_process(cfg_json: str, log_dir: str | None = None, ignore_sigint: bool = True) -> None:
    """A local worker process: Ctrl-C is the driver's to handle (it stops the workers and
    keeps the manifest consistent); log records go to ``OUT/logs/worker-<pid>.log``."""
    global _WORKER
    import logging
    import signal

    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    _drop_blender_script_paths()
    if log_dir is not None:
        handler = logging.FileHandler(Path(log_dir) / f"worker-{os.getpid()}.log")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        logging.basicConfig(level=logging.INFO, handlers=[handler], force=True)
    _WORKER = Worker(BlanketGenConfig.model_validate(json.loads(cfg_json)))


def run_in_process(task: dict) -> dict:
    if _WORKER is None:
        raise RuntimeError("worker process not initialised")
    return _WORKER.run(task)


def run_with_config(cfg_json: str, task: dict) -> dict:
    """For Ray: a task brings its config; the process keeps its Worker between tasks (Ray
    handles the worker's signals itself)."""
    _drop_blender_script_paths()
    if _WORKER is None or _WORKER.cfg.model_dump_json() != BlanketGenConfig.model_validate(json.loads(cfg_json)).model_dump_json():
        init_process(cfg_json, ignore_sigint=False)
    return _WORKER.run(task)
