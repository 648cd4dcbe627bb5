"""Seconds per frame of quality control's geometry, this tree against a git revision, in one
process, with the outputs compared.

    .venv/bin/python benchmarks/qc_speed.py --baseline REV [--frames 4] [--repeats 3]

Quality control checks every simulated frame a video keeps (simulate.qc.FrameQC.check):
winding numbers for the raw contact and for what projection leaves inside, closest points
for the projection, and winding numbers again for the render-time surface (~90k points).
This drapes one 75 x 75 blanket over anny's knee bend with newton (cloth_settings.knee_job)
and runs the three geometric kernels on each frame: mesh.inside.inside over the blanket and
over its render surface (within RENDER_SURFACE_WITHIN_M of the body), and
simulate.quality.resolve_penetration over the blanket pushed 3 cm into the body (so that
some of it is inside). Each at REV (its mesh/inside.py, mesh/closest.py and
simulate/quality.py) and here, interleaved; printed: best seconds, the ratio, and whether the
outputs are identical. Then one whole FrameQC.check a frame here. The machine is noisy:
compare the ratios.
"""

from __future__ import annotations

import argparse
import sys
import time
import types

import numpy as np

from at_revision import module_at
from blanketgen.config import BlanketGenConfig
from blanketgen.mesh import inside
from blanketgen.mesh.subdivision import grid_size, subdivide_grid
from blanketgen.newton.cloth import NewtonCloth
from blanketgen.simulate import quality
from blanketgen.simulate.qc import RENDER_SURFACE_WITHIN_M, FrameQC
from cloth_settings import knee_job


def modules_at(rev: str) -> tuple[types.ModuleType, types.ModuleType]:
    """mesh.inside and simulate.quality as ``rev`` has them, quality's closest points from
    ``rev``'s mesh/closest.py too."""
    old_quality = module_at(rev, "simulate/quality.py")
    old_quality.closest_points = module_at(rev, "mesh/closest.py").closest_points
    return module_at(rev, "mesh/inside.py"), old_quality


def best_of(repeats: int, fn, *args) -> tuple[float, object]:
    """The best seconds of ``repeats`` calls of fn(*args), and its output."""
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t)
    return best, out


def same(a, b) -> bool:
    if isinstance(a, tuple):
        return all(same(x, y) for x, y in zip(a, b, strict=True))
    return bool(np.array_equal(a, b)) if isinstance(a, np.ndarray) else a == b


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="git revision to compare with")
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    cfg = BlanketGenConfig().with_overrides(**{"cloth.backend": "newton"})
    job = knee_job(cfg, a.frames, 6)
    blankets = NewtonCloth().simulate(job)[:, 0]
    collider = job.colliders[0]
    body = collider.vertices[:: job.substeps]
    old_inside, old_quality = modules_at(a.baseline)
    kernels = {
        "inside, blanket": lambda m, b, v: m.inside(b, v, collider.faces),
        "inside, render surface": lambda m, b, v: m.inside(
            subdivide_grid(b, grid_size(len(b)), cfg.render.subdivision_levels),
            v,
            collider.faces,
            within_m=RENDER_SURFACE_WITHIN_M,
        ),
        "resolve_penetration": lambda m, b, v: m.resolve_penetration(
            b - np.float32(0.03) * job.plan.normal.astype(np.float32), v, collider.faces, 0.003
        ),
    }
    here = {"inside, blanket": inside, "inside, render surface": inside, "resolve_penetration": quality}
    there = {"inside, blanket": old_inside, "inside, render surface": old_inside, "resolve_penetration": old_quality}
    print(f"{'per frame (s)':26s} {a.baseline:>9s} {'here':>8s} {'speed-up':>9s}  identical")
    total = [0.0, 0.0]
    for name, kernel in kernels.items():
        times = [0.0, 0.0]
        identical = True
        for b, v in zip(blankets, body, strict=False):
            t_old, r_old = best_of(a.repeats, kernel, there[name], b, v)
            t_new, r_new = best_of(a.repeats, kernel, here[name], b, v)
            times[0], times[1] = times[0] + t_old, times[1] + t_new
            identical &= same(r_old, r_new)
        n = len(blankets)
        total = [total[0] + times[0] / n, total[1] + times[1] / n]
        print(f"{name:26s} {times[0] / n:9.3f} {times[1] / n:8.3f} {times[0] / times[1]:8.2f}x  {identical}")
    print(f"{'the three together':26s} {total[0]:9.3f} {total[1]:8.3f} {total[0] / total[1]:8.2f}x")
    qc = FrameQC(cfg.qc, cfg.qc.projection_margin_m, job.plan, [("person", body, collider.faces)], render_levels=2)
    t, _ = best_of(a.repeats, lambda: [qc.check(i, b) for i, b in enumerate(blankets)])
    print(f"one FrameQC.check here: {t / len(blankets):.3f} s a frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
