"""Progress of a run on the terminal: one bar for the run (frames/s, ETA) and one line per
worker (frames it rendered, its rate). Frames count as done when rendered, or when they
are dropped (a failed simulation's remaining frames), so the bar always reaches its end.
"""

from __future__ import annotations

import time

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


class RunProgress:
    def __init__(self, console: Console | None = None) -> None:
        self.progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
            refresh_per_second=2,
        )
        self.run_task: TaskID | None = None
        self.workers: dict[str, tuple[TaskID, float, int]] = {}
        self.t0 = time.perf_counter()
        self.done = 0

    def start(self, total: int) -> None:
        self.progress.start()
        self.t0 = time.perf_counter()
        self.run_task = self.progress.add_task("run", total=total, rate="")

    def executor(self, name: str) -> None:
        self.progress.console.print(f"executor: {name}")

    def advance(self, frames: int, worker: str | None) -> None:
        self.done += frames
        rate = self.done / max(1e-9, time.perf_counter() - self.t0)
        if self.run_task is None:
            raise RuntimeError("RunProgress.advance before start")
        self.progress.update(self.run_task, advance=frames, rate=f"{rate:.2f} frames/s")
        if worker is None:
            return
        if worker not in self.workers:
            tid = self.progress.add_task(f"  worker {worker}", total=None, rate="")
            self.workers[worker] = (tid, time.perf_counter(), 0)
        tid, t0, n = self.workers[worker]
        n += frames
        self.workers[worker] = (tid, t0, n)
        self.progress.update(tid, completed=n, rate=f"{n / max(1e-9, time.perf_counter() - self.t0):.2f} frames/s")

    def stop(self) -> None:
        self.progress.stop()
