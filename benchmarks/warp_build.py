"""warp's CPU build options as a lever on newton's cloth time, each against the default build
in one process.

    .venv/bin/python benchmarks/warp_build.py [--frames 6] [--settle 4] [--repeats 2]

warp compiles every kernel module with clang at -O2 for the host CPU (-march=native, fused
multiply-add on, the grid-stride launch); a module option changes that and rebuilds the module
(once: warp caches each build under ~/.cache/warp). The variants: -O3, -O3 with
-ffast-math, the lean launch (no grid-stride loop) and no FMA fusion, set on every newton module.
Each simulates the knee bend of cloth_levers.py (75 x 75, 60 Hz samples); printed: the best
seconds per simulated frame of --repeats runs (the variants interleaved, forward then backward),
the ratio to the default build, and how far its blanket ends from the default's.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import warp as wp
from warp._src.context import user_modules

from blanketgen.config import BlanketGenConfig
from blanketgen.newton.cloth import NewtonCloth
from cloth_settings import knee_job

VARIANTS: dict[str, dict] = {
    "default (-O2)": {},
    "-O3": {"optimization_level": 3},
    "-O3 -ffast-math": {"optimization_level": 3, "cpu_compiler_flags": f"{wp.config.cpu_compiler_flags} -ffast-math"},
    "lean launch": {"default_grid_stride": False},
    "no FMA fusion": {"fuse_fp": False},
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--settle", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    cfg = BlanketGenConfig().with_overrides(**{"cloth.backend": "newton"})
    sim, job, warm = NewtonCloth(), knee_job(cfg, a.frames, a.settle), knee_job(cfg, 1, 0)
    sim.simulate(warm)  # newton's modules loaded, so that they can be listed
    modules = [m for name, m in user_modules.items() if name.startswith("newton")]
    defaults = {m.name: dict(m.options) for m in modules}

    def build(options: dict) -> None:
        for m in modules:
            m.options.clear()
            m.options.update({**defaults[m.name], **options})
            m.mark_modified()
        sim.simulate(warm)  # rebuilt (or loaded from warp's cache) before the timed run

    for name, options in VARIANTS.items():
        t = time.perf_counter()
        build(options)
        print(f"built {name} in {time.perf_counter() - t:.0f} s", flush=True)
    best: dict[str, float] = {}
    out: dict[str, np.ndarray] = {}
    names = list(VARIANTS)
    for r in range(a.repeats):
        for name in names if r % 2 == 0 else names[::-1]:
            build(VARIANTS[name])
            t = time.perf_counter()
            out[name] = sim.simulate(job)
            best[name] = min(best.get(name, np.inf), (time.perf_counter() - t) / (a.frames + a.settle))
    base = best[names[0]]
    print(f"\n{'warp build':18s} {'s/frame':>8s} {'ratio':>6s} {'from default: mean / max mm':>28s}")
    for name in names:
        d = np.linalg.norm(out[name] - out[names[0]], axis=-1) * 1000
        same = " (the same bytes)" if np.array_equal(out[name], out[names[0]]) else ""
        print(f"{name:18s} {best[name]:8.3f} {best[name] / base:6.2f} {d.mean():13.2f} / {d.max():6.2f}{same}")
    build({})
    return 0


if __name__ == "__main__":
    sys.exit(main())
