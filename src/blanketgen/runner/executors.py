"""Where tasks run: in the driver (``--workers 1``), in local worker processes with one
Blender each (``--workers N``), or on a Ray cluster (``--executor ray``). The driver hands
out tasks and waits for whichever finishes first; it never needs to know which is which.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

from blanketgen.config import BlanketGenConfig
from blanketgen.extras import require
from blanketgen.runner.tasks import Result, Task, from_wire, to_wire
from blanketgen.runner.worker import Worker, init_process, run_in_process, run_with_config

log = logging.getLogger(__name__)

EXECUTORS: tuple[str, ...] = ("local", "ray")


class Executor(Protocol):
    name: str
    capacity: int  # tasks it runs at once

    def submit(self, task: Task) -> Any:
        """Start a task; returns a handle for ``wait`` and ``result``."""
        ...

    def wait(self, handles: list[Any], timeout: float = 0.25) -> list[Any]:
        """The handles that finished (possibly none after ``timeout`` seconds)."""
        ...

    def result(self, handle: Any) -> Result:
        """The finished task's result, or its exception raised here."""
        ...

    def shutdown(self, wait: bool = True) -> None: ...


class _FutureExecutor:
    """Executors whose handles are concurrent.futures Futures of wire-form results."""

    def wait(self, handles: list[Any], timeout: float = 0.25) -> list[Any]:
        done, _ = wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def result(self, handle: Any) -> Result:
        return from_wire(handle.result())


class InlineExecutor(_FutureExecutor):
    """Runs each task in the calling process, when it is submitted."""

    def __init__(self, worker: Worker) -> None:
        self.worker = worker
        self.capacity = 1
        self.name = "local, 1 process"

    def submit(self, task: Task) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(to_wire(self.worker.run(task)))
        except KeyboardInterrupt:
            raise
        except Exception as err:  # noqa: BLE001 - handed to the driver like a remote failure
            fut.set_exception(err)
        return fut

    def wait(self, handles: list[Any], timeout: float = 0.0) -> list[Any]:
        return [h for h in handles if h.done()][:1]

    def shutdown(self, wait: bool = True) -> None:
        pass


class ProcessExecutor(_FutureExecutor):
    """N worker processes (spawned, so each has a clean Blender), one task at a time each."""

    def __init__(self, cfg: BlanketGenConfig, workers: int, log_dir: str | None = None) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=init_process, initargs=(cfg.model_dump_json(), log_dir)
        )
        self.capacity = workers
        self.name = f"local, {workers} processes"

    def submit(self, task: Task) -> Future:
        return self.pool.submit(run_in_process, to_wire(task))

    def shutdown(self, wait: bool = True) -> None:
        """After a finished run: let the workers exit. After an interrupt: stop them now
        rather than wait for a long render (their partial output is redone on resume)."""
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        manager = getattr(self.pool, "_executor_manager_thread", None)  # shutdown forgets it
        self.pool.shutdown(wait=wait, cancel_futures=True)
        if not wait:
            for p in procs:
                if p.is_alive():
                    p.terminate()
            deadline = time.monotonic() + 10.0
            for p in procs:
                p.join(timeout=max(0.0, deadline - time.monotonic()))
                if p.is_alive():
                    p.kill()
            # Wait for the pool's manager thread too: it closes its wake-up pipe as it ends,
            # and if that races with the interpreter's exit hook (which writes to the same
            # pipe, unlocked, in Python 3.11) the user sees an OSError traceback after Ctrl-C.
            if manager is not None:
                manager.join(timeout=10.0)
                if manager.is_alive():
                    log.warning("the worker pool did not shut down within 10 s; exiting anyway")


class SharedFolderError(ValueError):
    """Ray workers that cannot see the output folder (multi-machine runs need it shared)."""


def _marker_seen(path: str, token: str) -> tuple[str, bool]:
    import socket
    from pathlib import Path

    p = Path(path)
    return socket.gethostname(), p.exists() and p.read_text() == token


def check_shared_folder(out: str, seen: dict[str, bool]) -> None:
    """``seen``: per Ray node, whether it read the marker the driver wrote into ``out``."""
    blind = sorted(node for node, ok in seen.items() if not ok)
    if blind:
        raise SharedFolderError(
            f"Ray node(s) {', '.join(blind)} cannot see the output folder {out}: every worker writes its "
            "frames there, so --out must be a folder shared by all machines (NFS, a cluster file system) "
            "at the same path"
        )


class RayExecutor:
    """The same tasks as Ray tasks: simulation asks for a CPU, rendering for a CPU and, if
    given, a share of a GPU (``render_gpus``), so a cluster keeps both kinds busy. Workers
    write into OUT themselves: at start, every node must read a marker the driver wrote."""

    def __init__(
        self,
        cfg: BlanketGenConfig,
        address: str | None = None,
        workers: int | None = None,
        render_gpus: float = 0.0,
        out: str | None = None,
    ) -> None:
        require("ray", "--executor ray")
        import ray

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
        if out is not None:
            self._check_nodes(out)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = max(1, cpus if workers is None else min(workers, cpus))
        self.name = f"ray ({address or 'local instance'}, {self.capacity} slots)"

    def _check_nodes(self, out: str) -> None:
        import uuid
        from pathlib import Path

        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        token = uuid.uuid4().hex
        marker = Path(out) / f".ray_check_{token[:8]}"
        marker.write_text(token)
        try:
            probe = self.ray.remote(num_cpus=0)(_marker_seen)
            nodes = [n for n in self.ray.nodes() if n.get("Alive")]
            refs = {
                n["NodeManagerAddress"]: probe.options(
                    scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)
                ).remote(str(marker), token)
                for n in nodes
            }
            seen = {
                f"{addr} ({host})": ok for addr, (host, ok) in zip(refs, self.ray.get(list(refs.values())), strict=True)
            }
        finally:
            marker.unlink(missing_ok=True)
        check_shared_folder(out, seen)

    def submit(self, task: Task) -> Any:
        fn = self.sim if task.kind == "simulate" else self.render
        return fn.remote(self.cfg_json, to_wire(task))

    def wait(self, handles: list[Any], timeout: float = 0.25) -> list[Any]:
        done, _ = self.ray.wait(handles, num_returns=1, timeout=timeout)
        return done

    def result(self, handle: Any) -> Result:
        try:
            return from_wire(self.ray.get(handle))
        except self.ray.exceptions.RayTaskError as err:
            cause = getattr(err, "cause", None)
            raise (cause if isinstance(cause, BaseException) else err) from None

    def shutdown(self, wait: bool = True) -> None:
        if self._owns:
            self.ray.shutdown()


def check_executor(kind: str) -> None:
    """The one check of an executor kind (the runner calls it before planning, so a typo
    fails before any work)."""
    if kind not in EXECUTORS:
        raise ValueError(f"--executor {kind}: allowed {', '.join(EXECUTORS)}")


def make_executor(
    kind: str,
    cfg: BlanketGenConfig,
    worker: Worker,
    workers: int,
    ray_address: str | None = None,
    render_gpus: float = 0.0,
    log_dir: str | None = None,
    out: str | None = None,
) -> Executor:
    check_executor(kind)
    if kind == "ray":
        return RayExecutor(cfg, ray_address, workers if workers > 1 else None, render_gpus, out)
    if workers <= 1:
        return InlineExecutor(worker)
    return ProcessExecutor(cfg, workers, log_dir)
