"""Where tasks run: in the driver (``--workers 1``), in local worker processes with one
Blender each (``--workers N``), or on a Ray cluster (``--executor ray``). The driver hands
out tasks and waits for whichever finishes first; it never needs to know which is which.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from blanketgen.config import BlanketGenConfig
from blanketgen.runner.worker import Worker, init_process, run_in_process, run_with_config


class InlineExecutor:
    """Runs each task in the calling process, when it is submitted."""

    def __init__(self, worker: Worker) -> None:
        self.worker = worker
        self.capacity = 1
        self.name = "local, 1 process"

    def submit(self, task: dict) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(self.worker.run(task))
        except BaseException as err:  # noqa: BLE001 - handed to the driver like a remote failure
            if isinstance(err, KeyboardInterrupt):
                raise
            fut.set_exception(err)
        return fut

    def wait(self, handles: list[Future], timeout: float = 0.0) -> list[Future]:
        return [h for h in handles if h.done()][:1]

    @staticmethod
    def result(handle: Future) -> dict:
        return handle.result()

    def shutdown(self, wait: bool = True) -> None:
        pass


class ProcessExecutor:
    """N worker processes (spawned, so each has a clean Blender), one task at a time each."""

    def __init__(self, cfg: BlanketGenConfig, workers: int, log_dir: str | None = None) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=init_process,
                                        initargs=(cfg.model_dump_json(), log_dir))
        self.capacity = workers
        self.name = f"local, {workers} processes"

    def submit(self, task: dict) -> Future:
        return self.pool.submit(run_in_process, task)

    def wait(self, handles: list[Future], timeout: float = 0.25) -> list[Future]:
        """What finished; after `timeout` s possibly nothing (the driver then looks for
        blanket chunks a running simulation has streamed)."""
        done, _ = wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    @staticmethod
    def result(handle: Future) -> dict:
        return handle.result()

    def shutdown(self, wait: bool = True) -> None:
        """After a finished run: let the workers exit. After an interrupt: stop them now
        rather than wait for a long render (their partial output is redone on resume)."""
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=wait, cancel_futures=True)
        if not wait:
            for p in procs:
                if p.is_alive():
                    p.terminate()


class RayExecutor:
    """The same tasks as Ray tasks: simulation asks for a CPU, rendering for a CPU and, if
    given, a share of a GPU (``render_gpus``), so a cluster keeps both kinds busy."""

    def __init__(self, cfg: BlanketGenConfig, address: str | None = None, workers: int | None = None,
                 render_gpus: float = 0.0) -> None:
        try:
            import ray
        except ImportError:  # pragma: no cover - ray is a dependency
            raise RuntimeError("--executor ray needs the 'ray' package") from None
        self.ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
            if address:
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = workers or os.cpu_count() or 1
            ray.init(**kwargs)
            self._owns = True
        else:
            self._owns = False
        self.cfg_json = cfg.model_dump_json()
        remote = ray.remote(max_retries=0)(run_with_config)
        self.sim = remote.options(num_cpus=1)
        self.render = remote.options(num_cpus=1, num_gpus=render_gpus) if render_gpus else remote.options(num_cpus=1)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = max(1, cpus if workers is None else min(workers, cpus))
        self.name = f"ray ({address or 'local instance'}, {self.capacity} slots)"

    def submit(self, task: dict):
        fn = self.sim if task["kind"] == "simulate" else self.render
        return fn.remote(self.cfg_json, task)

    def wait(self, handles: list, timeout: float = 0.25) -> list:
        done, _ = self.ray.wait(handles, num_returns=1, timeout=timeout)
        return done

    def result(self, handle) -> dict:
        try:
            return self.ray.get(handle)
        except self.ray.exceptions.RayTaskError as err:
            cause = getattr(err, "cause", None)
            raise (cause if isinstance(cause, BaseException) else err) from None

    def shutdown(self, wait: bool = True) -> None:
        if self._owns:
            self.ray.shutdown()


def make_executor(kind: str, cfg: BlanketGenConfig, worker: Worker, workers: int, ray_address: str | None = None,
                  render_gpus: float = 0.0, log_dir: str | None = None):
    if kind == "ray":
        return RayExecutor(cfg, ray_address, workers if workers > 1 else None, render_gpus)
    if kind != "local":
        raise ValueError(f"--executor {kind}: allowed local, ray")
    if workers <= 1:
        return InlineExecutor(worker)
    return ProcessExecutor(cfg, workers, log_dir)


__all__ = ["InlineExecutor", "ProcessExecutor", "RayExecutor", "make_executor"]
