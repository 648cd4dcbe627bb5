"""Several CPU threads for VBD's particle solve. The particles of one colour are independent
(that is what the colouring is for), and warp's CPU launches release the GIL, so each colour's
``solve_elasticity`` launch runs as slices of its particles on a thread pool: the same bytes
as one launch, in less time on a machine with cores to spare."""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Any

MIN_SLICE = 256  # particles a thread takes at least: below that the hand-off costs more than it saves


def cpu_threads(asked: int) -> int:
    """``cloth.newton.cpu_threads``: 0 takes every core this process may run on."""
    return asked if asked > 0 else len(os.sched_getaffinity(0))


class _SlicedLaunch:
    """warp as newton's VBD solver sees it, but with the particle solve's launches sliced."""

    def __init__(self, wp: Any, kernel: Any, pool: ThreadPoolExecutor, threads: int) -> None:
        self._wp, self._kernel, self._pool, self._threads = wp, kernel, pool, threads

    def __getattr__(self, name: str) -> Any:
        return getattr(self._wp, name)

    def launch(self, *args: Any, **kwargs: Any) -> Any:
        kernel = kwargs.get("kernel", args[0] if args else None)
        dim = kwargs.get("dim")
        if args or kernel is not self._kernel or not isinstance(dim, int) or dim < 2 * MIN_SLICE:
            return self._wp.launch(*args, **kwargs)
        ids = kwargs["inputs"][1]  # solve_elasticity(dt, particle_ids_in_color, ...)
        n = min(self._threads, dim // MIN_SLICE)
        cuts = [dim * k // n for k in range(n + 1)]
        jobs = [
            self._pool.submit(
                self._wp.launch,
                **{**kwargs, "dim": b - a, "inputs": [kwargs["inputs"][0], ids[a:b], *kwargs["inputs"][2:]]},
            )
            for a, b in itertools.pairwise(cuts)
        ]
        for job in jobs:
            job.result()
        return None


@contextmanager
def sliced_particle_solve(threads: int) -> Iterator[None]:
    """While inside, newton's VBD solver runs each colour's particle solve on ``threads`` CPU threads."""
    if threads < 2:
        yield
        return
    from newton._src.solvers.vbd import solver_vbd  # newton's own module: the kernel and its warp

    if not hasattr(solver_vbd, "solve_elasticity"):  # another newton layout: one thread, as warp runs it
        yield
        return
    plain = solver_vbd.wp
    with ThreadPoolExecutor(threads, thread_name_prefix="vbd") as pool:
        solver_vbd.wp = _SlicedLaunch(plain, solver_vbd.solve_elasticity, pool, threads)  # type: ignore[assignment]
        try:
            yield
        finally:
            solver_vbd.wp = plain
