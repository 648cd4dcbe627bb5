"""Seconds per frame of the raster renderer, against a baseline in the same process, with the
renderer gates.

    .venv/bin/python benchmarks/render_speed.py [--frames 3] [--size 1080x1920] [--repeats 3]
        [--baseline REV] [--gates]

Renders the demo's draped knee bend (render_backends.demo_scene) in mode 'blanket', the
variants in turn, each --repeats times, and prints each one's best seconds per frame and the
ratio to the first row: the renderer at git revision REV (its raster/renderer.py,
raster/shaders.py and mesh/subdivision.py over this tree's other modules), when given; this
tree's renderer at render.subdivision_levels always (render.raster_cell_px 0); and at the
default config. --gates adds each row's alpha IoU and colour difference against Cycles (the
gates: IoU >= 0.99, colour <= 0.05), and the default's for mode 'source'. The machine is
noisy: compare the ratio, not the seconds.
"""

from __future__ import annotations

import argparse
import time
import types
from dataclasses import replace
from typing import Any

import numpy as np

from at_revision import module_at
from blanketgen.blender.cycles import CyclesRenderer
from blanketgen.raster.renderer import RasterRenderer
from render_backends import demo_scene, gate_figures


def renderer_at(rev: str) -> type:
    """RasterRenderer as git revision ``rev`` has it: its renderer module, with the names it
    takes from its shaders and subdivision modules taken from that revision too."""
    renderer = module_at(rev, "raster/renderer.py")
    for helper in (module_at(rev, "raster/shaders.py"), module_at(rev, "mesh/subdivision.py")):
        for name, value in vars(helper).items():
            if not name.startswith("_") and name in vars(renderer) and not isinstance(value, types.ModuleType):
                setattr(renderer, name, value)
    return renderer.RasterRenderer


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--size", default="1080x1920", help="width x height")
    ap.add_argument("--repeats", type=int, default=3, help="renders of the frames per variant; the best counts")
    ap.add_argument("--baseline", help="also the renderer at this git revision, as the first row")
    ap.add_argument("--gates", action="store_true", help="compare with Cycles (slow: tens of s a frame)")
    ap.add_argument("--samples", type=int, default=64, help="Cycles samples (the default config's)")
    args = ap.parse_args()
    W, H = (int(v) for v in args.size.split("x"))
    make_job, frames = demo_scene(args.frames, W, H, args.samples)
    job = make_job("blanket")
    fixed = job.settings.model_copy(update={"raster_cell_px": 0.0})
    variants: list[tuple[str, Any, Any]] = []
    if args.baseline:
        variants.append((f"renderer at {args.baseline}", renderer_at(args.baseline)(), job))
    variants.append((f"levels {fixed.subdivision_levels} always", RasterRenderer(), replace(job, settings=fixed)))
    variants.append((f"raster_cell_px {job.settings.raster_cell_px:g}", RasterRenderer(), job))
    seconds: dict[str, list[float]] = {name: [] for name, _, _ in variants}
    renders: dict[str, list[np.ndarray]] = {}
    for _ in range(args.repeats):  # interleaved, so that the machine's load falls on every row alike
        for name, renderer, rj in variants:
            t = time.perf_counter()
            renders[name] = list(renderer.render(rj, frames))
            seconds[name].append((time.perf_counter() - t) / len(frames))
    cycles = list(CyclesRenderer().render(job, frames)) if args.gates else None
    first = min(seconds[variants[0][0]])
    print(f"{'blanket mode, ' + args.size:32s} {'s/frame':>8s} {'speed-up':>9s} {'IoU':>7s} {'colour (R G B)':>21s}")
    for name, _, _ in variants:
        best = min(seconds[name])
        row = f"{name:32s} {best:8.3f} {first / best:8.2f}x"
        if cycles is not None:
            iou, d = gate_figures(cycles, renders[name])
            row += f" {iou:7.4f} {d[0]:7.3f}{d[1]:7.3f}{d[2]:7.3f}"
        print(row)
    if args.gates:
        source = make_job("source")
        iou, d = gate_figures(
            list(CyclesRenderer().render(source, frames)), list(RasterRenderer().render(source, frames))
        )
        print(f"{'source mode, default':32s} {'':8s} {'':9s} {iou:7.4f} {d[0]:7.3f}{d[1]:7.3f}{d[2]:7.3f}")
    print(f"raster on: {variants[-1][1].renderer_name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
