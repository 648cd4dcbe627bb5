"""Do the cloth backends' blankets fail quality control the same way? A QC-firing scene
through every registered backend (issue 12's "same QC reasons" gate).

    .venv/bin/python benchmarks/qc_reasons.py [STEP_M]

The demo's knee-bend body, held still for the 24 settling frames, then slid sideways along
the bed's width by STEP_M (0.15) metres per frame for 13 frames, out from under its
blanket (20 x 20 grid). Each backend's frames go through simulate.qc.FrameQC as the runner
does; printed: frames kept and the reason the segment ended.
"""

from __future__ import annotations

import sys

import numpy as np

from blanketgen.body.anny_model import AnnyBody
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.demo import knee_bend_poses, look_at
from blanketgen.scene.placement import plan_scene
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider
from blanketgen.simulate.qc import FrameQC
from blanketgen.simulate.registry import CLOTH_BACKENDS, make_cloth


def reason_of(name: str, job: ClothJob, check: FrameQC) -> tuple[int, str]:
    """Frames the backend's blanket keeps under quality control, and why it stopped."""

    def on_frame(i: int, blankets: np.ndarray) -> bool:
        if check.check(i, blankets[0]) is None:
            return False
        check.commit()
        return True

    return len(make_cloth(name).simulate(job, on_frame)), check.reason


def main() -> int:
    step = float(sys.argv[1]) if len(sys.argv) > 1 else 0.15
    n = 14
    body = AnnyBody().pose(knee_bend_poses(32)[10:11].repeat(n, 0), np.zeros(10), None, root_world=np.zeros((n, 3)))
    E = np.tile(look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (n, 1, 1))
    cfg = BlanketGenConfig().with_overrides(**{"cloth.grid_quads": 20, "schedule.settle_frames": 24})
    plan = plan_scene(body.vertices, body.joints, E, cfg.scene, 20)
    shift = np.maximum(np.arange(n) - 1, 0)[:, None, None] * step * plan.bed.axes[1][None, None, :]
    verts = (body.vertices + shift).astype(np.float32)
    job = ClothJob((Collider(0, verts, body.faces),), (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads),), plan,
                   cfg.cloth, cfg.schedule.settle_frames, fps=30.0)
    print(f"body slid sideways {step} m per frame after settling, {n} frames")
    for name in sorted(CLOTH_BACKENDS):
        kept, reason = reason_of(name, job, FrameQC(cfg.qc, cfg.cloth.collision_distance_m, plan, [("person_0", verts, body.faces)]))
        print(f"{name:10s} kept {kept:3d} frames, ended: {reason}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
