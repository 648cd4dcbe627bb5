"""What a change of newton's cloth settings costs: the demo's knee bend simulated under a
baseline and a candidate config in one process, interleaved (the machine is noisy).

    .venv/bin/python benchmarks/cloth_settings.py [--frames 8] [--settle 4] [--repeats 4]
        [--base cloth.newton.steps_per_frame=20 --base cloth.newton.contact_ke=1e5] [--set FIELD=VALUE ...]

Both start from the default config; ``--base`` overrides make the baseline, ``--set`` the
candidate (none: the defaults). One 75 x 75 blanket over anny's knee bend, 60 Hz body samples
(two a frame, as the demo's poses_60Hz give), ``--settle`` settling frames counted as
simulated frames. The two alternate which goes first. Printed: seconds per simulated frame
of each (the best of ``--repeats``),
their ratio, and whether the two blankets are the same bytes.
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np

from blanketgen.body.anny_model import AnnyBody
from blanketgen.config import BlanketGenConfig
from blanketgen.newton.cloth import NewtonCloth
from blanketgen.runner.demo import knee_bend_poses, look_at
from blanketgen.scene.placement import plan_scene
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider


def knee_job(cfg: BlanketGenConfig, frames: int, settle: int) -> ClothJob:
    body = AnnyBody().pose(
        knee_bend_poses(2 * frames, fps=60.0), np.zeros(10), None, root_world=np.zeros((2 * frames, 3))
    )
    E = look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0]))[None]
    plan = plan_scene(body.vertices[:1], body.joints[:1], E, cfg.scene, cfg.cloth.grid_quads)
    return ClothJob(
        (Collider(0, body.vertices.astype(np.float32), body.faces, body.face_parts),),
        (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads, cfg.scene.blanket_size_m),),
        plan,
        cfg.cloth,
        settle,
        fps=30.0,
        substeps=2,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--settle", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument(
        "--base", action="append", default=[], metavar="FIELD=VALUE", help="the baseline's override (repeatable)"
    )
    ap.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE", help="the candidate's override (repeatable)"
    )
    a = ap.parse_args()
    configs = {
        name: BlanketGenConfig().with_overrides(**dict(kv.split("=", 1) for kv in kvs))
        for name, kvs in (("baseline", a.base), ("candidate", a.set))
    }
    jobs = {name: knee_job(cfg, a.frames, a.settle) for name, cfg in configs.items()}
    sim = NewtonCloth()
    sim.simulate(knee_job(configs["baseline"], 2, 0))  # warp's kernels compiled and loaded once
    best: dict[str, float] = {}
    digest: dict[str, str] = {}
    for r in range(a.repeats):
        for name in ("baseline", "candidate") if r % 2 == 0 else ("candidate", "baseline"):  # ABBA: no order bias
            job = jobs[name]
            t = time.perf_counter()
            out = sim.simulate(job)
            best[name] = min(best.get(name, np.inf), (time.perf_counter() - t) / (a.frames + a.settle))
            digest[name] = hashlib.sha1(out.tobytes()).hexdigest()[:12]
    for name in jobs:
        print(
            f"{name:10s} {best[name]:.3f} s per simulated frame  ({' '.join(a.base if name == 'baseline' else a.set) or 'defaults'})"
        )
    print(
        f"candidate / baseline: {best['candidate'] / best['baseline']:.2f}x the time; "
        f"blankets {'the same bytes' if digest['candidate'] == digest['baseline'] else 'differ'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
