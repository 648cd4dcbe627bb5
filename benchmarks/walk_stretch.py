"""How far newton's blanket stretches on walking people, by solver steps (the measurements
behind ``cloth.newton.max_body_step_m``).

    .venv/bin/python benchmarks/walk_stretch.py OUT [--swing 0.65] [--person 1] [--frames 12]
        [--steps 24,48] [--camera follow|circle]

Writes standing_yield.py's scene into OUT (reused when there), then simulates one person's
first segment with quality control off, once per fixed step count (``cloth.newton.max_body_step_m``
0) and once at the defaults (the rule), and prints the fastest body vertex's move a frame
and, per frame, the grid's 99th-percentile edge stretch that ``qc.max_stretch`` (1.5)
judges, with the step count each run took.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from blanketgen.body.factory import make_body_model
from blanketgen.config import BlanketGenConfig
from blanketgen.newton.cloth import NewtonCloth
from blanketgen.newton.settings import steps_per_sample
from blanketgen.runner.context import build_context
from blanketgen.runner.simulation import prepare_segment
from blanketgen.simulate.quality import stretch_ratio
from blanketgen.testing.scenes import write_circling, write_standing


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--swing", type=float, default=0.65)
    ap.add_argument("--person", type=int, default=1)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--steps", default="24,48", help="fixed solver steps a frame to compare with the rule")
    ap.add_argument("--camera", choices=("follow", "circle"), default="follow")
    a = ap.parse_args()
    if not (a.out / "sequenceFiles").exists():
        (write_circling(a.out, 40, a.swing) if a.camera == "circle" else write_standing(a.out, 40, 480, a.swing))
    pkl = next((a.out / "sequenceFiles").glob("*/*.pkl"))
    body = make_body_model("anny")
    runs = [
        (f"{n} steps", {"cloth.newton.steps_per_frame": n, "cloth.newton.max_body_step_m": 0.0})
        for n in map(int, a.steps.split(","))
    ]
    runs.append(("the rule", {}))
    for name, over in runs:
        cfg = BlanketGenConfig().with_overrides(**{"cloth.backend": "newton", **over})
        ctx = build_context(cfg, body, pkl, pkl.parent.name, a.out)
        job = prepare_segment(ctx, cfg, a.person, 0, min(ctx.n, a.frames)).job
        stretch: list[float] = []

        def keep(i, blankets, stretch=stretch, job=job):
            stretch.append(stretch_ratio(blankets[0], job.plan.blanket_vertices, job.plan.blanket_quads))
            return True

        t = time.perf_counter()
        NewtonCloth().simulate(job, keep)
        print(
            f"{name:>9} ({steps_per_sample(job) * job.substeps} a frame; bodies up to {1000 * job.furthest_move_m:.0f} mm a "
            f"sample; {time.perf_counter() - t:.0f} s): p99 edge stretch {' '.join(f'{s:.2f}' for s in stretch)}; "
            f"max {max(stretch):.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
