"""Batched newton cloth: K segments as worlds of one model, simulated video frames per second
summed over the worlds (the goal is >= 1,000 for 75 x 75).

    .venv/bin/python benchmarks/gpu_batch.py [--device cuda] [--worlds 1,8,64] [--frames 30] [--grid 75]

Each world is the demo's knee bend (anny, 30 Hz poses here, so one body sample per frame),
its subject turned by a different angle about the bed's normal so that no two worlds share
a body mesh. Settling frames count as simulated frames (they cost the same). It runs on a
CPU too (``--device cpu --worlds 1,2 --frames 4``), where the worlds run one after another
on one thread and the figure stays flat.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.body.anny_model import AnnyBody
from blanketgen.config import BlanketGenConfig
from blanketgen.newton.cloth import NewtonCloth
from blanketgen.runner.demo import knee_bend_poses, look_at
from blanketgen.scene.placement import plan_scene
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider


def knee_jobs(k: int, frames: int, grid: int, settle: int) -> list[ClothJob]:
    body = AnnyBody().pose(
        knee_bend_poses(max(frames, 2))[:frames], np.zeros(10), None, root_world=np.zeros((frames, 3))
    )
    E = np.tile(look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (frames, 1, 1))
    cfg = BlanketGenConfig().with_overrides(**{"cloth.grid_quads": grid, "schedule.settle_frames": settle})
    plan = plan_scene(body.vertices, body.joints, E, cfg.scene, grid)
    jobs = []
    for w in range(k):
        R = Rotation.from_rotvec(np.deg2rad(0.5 * w) * plan.normal).as_matrix().astype(np.float32)
        verts = body.vertices @ R.T
        jobs.append(
            ClothJob(
                (Collider(0, verts, body.faces),),
                (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads, cfg.scene.blanket_size_m),),
                plan,
                cfg.cloth,
                settle,
                fps=30.0,
            )
        )
    return jobs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda", help="cpu, cuda or cuda:N")
    ap.add_argument("--worlds", default="1,8,64", help="comma-separated batch sizes")
    ap.add_argument("--frames", type=int, default=30, help="video frames per world")
    ap.add_argument("--settle", type=int, default=24, help="settling frames per world")
    ap.add_argument("--grid", type=int, default=75, help="quads per blanket side")
    args = ap.parse_args()
    sim = NewtonCloth(args.device)
    sim.simulate_batch(knee_jobs(1, 2, args.grid, 1))  # warm-up: kernels compiled and loaded
    print(f"device {args.device}, {args.grid} x {args.grid} blankets, {args.settle} + {args.frames} frames per world")
    print(f"{'worlds':>7s} {'seconds':>9s} {'frames/s (all worlds)':>22s}")
    for k in (int(v) for v in args.worlds.split(",")):
        jobs = knee_jobs(k, args.frames, args.grid, args.settle)
        t = time.perf_counter()
        outs = sim.simulate_batch(jobs)
        sec = time.perf_counter() - t
        assert all(np.isfinite(o).all() and len(o) == args.frames for o in outs)
        print(f"{k:7d} {sec:9.1f} {k * (args.frames + args.settle) / sec:22.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
