"""Cycles against the raster backend on the same draped blanket, in one process.

    .venv/bin/python benchmarks/render_backends.py [--frames 3] [--size 1080x1920] [--samples 64]

Drapes a blanket over the demo's knee bend with the Blender cloth (the dissertation's settings),
then renders the same frames through `cycles` and `raster`, one right after the other:
seconds per frame each and their ratio, and the gate figures (alpha-mask IoU
at alpha > 0.5, mean absolute colour difference on pixels both cover, 0-1 scale), for the
blanket layer and for the demo's source render. The machine is noisy: compare the ratio,
not the seconds.
"""

from __future__ import annotations

import argparse
import resource
import time
from collections.abc import Callable

import numpy as np

from blanketgen.blender.cloth import BlenderCloth
from blanketgen.blender.cycles import CyclesRenderer
from blanketgen.body.anny_model import AnnyBody
from blanketgen.camera import Intrinsics
from blanketgen.config import BlanketGenConfig
from blanketgen.raster.renderer import RasterRenderer
from blanketgen.render.base import BlanketLook, RenderFrame, RenderJob
from blanketgen.runner.demo import knee_bend_poses, look_at
from blanketgen.scene.placement import plan_scene
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider


def demo_scene(n: int, W: int, H: int, samples: int) -> tuple[Callable[[str], RenderJob], list[RenderFrame]]:
    """The demo's knee bend draped with Blender's cloth (the dissertation's settings), seen at
    W x H: a RenderJob for a mode, and the n frames."""
    body_model = AnnyBody()
    poses = knee_bend_poses(32)[10 : 10 + n]
    body = body_model.pose(poses, np.zeros(10), None, root_world=np.zeros((n, 3)))
    E = np.tile(look_at(np.array([0.0, 2.3, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (n, 1, 1))
    cfg = BlanketGenConfig().with_overrides(**{"render.samples": samples})
    plan = plan_scene(body.vertices, body.joints, E, cfg.scene, cfg.cloth.grid_quads)
    t = time.perf_counter()
    job = ClothJob(
        (Collider(0, body.vertices, body.faces),),
        (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads, cfg.scene.blanket_size_m),),
        plan,
        cfg.cloth,
        cfg.schedule.settle_frames,
        fps=30.0,
    )
    blanket = BlenderCloth().simulate(job)[:, 0]
    print(f"draped {n} frames ({cfg.cloth.grid_quads}^2 quads) in {time.perf_counter() - t:.1f} s")
    K = Intrinsics(1.05 * H, 1.05 * H, (W - 1) / 2.0, (H - 1) / 2.0, W, H)
    frames = [RenderFrame(E[i], [body.vertices[i]], [blanket[i]]) for i in range(n)]
    look = (BlanketLook(0, plan.blanket_quads, (0.8, 0.25, 0.35)),)
    return (lambda mode: RenderJob(K, [body.faces], plan, look, cfg.render, mode)), frames


def gate_figures(cycles: list[np.ndarray], raster: list[np.ndarray]) -> tuple[float, list[float]]:
    """Alpha-mask IoU at alpha > 0.5 (worst frame) and mean absolute colour difference on the
    pixels both cover (R, G, B; 0-1 scale, mean over frames)."""
    ious, diffs = [], []
    for c, r in zip(cycles, raster, strict=True):
        a, b = c[..., 3] > 0.5, r[..., 3] > 0.5
        ious.append((a & b).sum() / max((a | b).sum(), 1))
        diffs.append(np.abs(c[..., :3] - r[..., :3])[a & b].mean(0))
    return float(min(ious)), np.mean(diffs, axis=0).tolist()


def compare_renderers(n: int, W: int, H: int, samples: int) -> list[dict]:
    """Render the demo's n draped frames with both renderers; per mode: seconds per frame
    each, IoU (worst frame), mean colour difference."""
    make_job, frames = demo_scene(n, W, H, samples)
    rows = []
    for mode in ("blanket", "source"):
        rj = make_job(mode)
        t = time.perf_counter()
        cycles = list(CyclesRenderer().render(rj, frames))
        tc = (time.perf_counter() - t) / n
        raster_renderer = RasterRenderer()
        t = time.perf_counter()
        raster = list(raster_renderer.render(rj, frames))
        tr = (time.perf_counter() - t) / n
        iou, diff = gate_figures(cycles, raster)
        rows.append(
            {
                "mode": mode,
                "cycles_s": tc,
                "raster_s": tr,
                "iou": iou,
                "colour_diff": diff,
                "raster_on": raster_renderer.renderer_name,
            }
        )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--size", default="1080x1920", help="width x height")
    ap.add_argument("--samples", type=int, default=64, help="Cycles samples (the default config's)")
    args = ap.parse_args()
    W, H = (int(v) for v in args.size.split("x"))
    rows = compare_renderers(args.frames, W, H, args.samples)
    print(f"{'mode':8s} {'cycles s/f':>11s} {'raster s/f':>11s} {'ratio':>7s} {'IoU':>7s} {'colour diff (R G B)':>22s}")
    for r in rows:
        d = r["colour_diff"]
        print(
            f"{r['mode']:8s} {r['cycles_s']:11.2f} {r['raster_s']:11.2f} {r['cycles_s'] / r['raster_s']:7.1f} {r['iou']:7.4f} "
            f"{d[0]:8.3f} {d[1]:6.3f} {d[2]:6.3f}"
        )
    print(
        f"raster on: {rows[0]['raster_on']}; peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
