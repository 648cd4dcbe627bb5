"""Do the cloth backends' blankets fail quality control the same way? QC-firing scenes
through every registered backend (the "same QC reasons" gate).

    .venv/bin/python benchmarks/qc_reasons.py [--scenes slide,sink,kick,lift] [--step 0.15]

Every scene starts from the demo's knee-bend body, held still for the 24 settling frames
under a 20 x 20 blanket, then moves it for 13 frames:

- ``slide``: sideways along the bed's width by STEP metres per frame, out from under the
  blanket (the blanket's draped side is in the body's way, so a solver may carry it along);
- ``sink``: down through the mattress by 0.1 m per frame, leaving the blanket on the bed
  (nothing holds the blanket up: it must fall off);
- ``kick``: the raised knee flexes the hip by a further 100 degrees in 4 frames (the knee,
  ~0.4 m from the hip, up through the blanket at ~5 m/s, below the collider's 6.75 m/s limit);
- ``lift``: the whole body rises 0.1 m per frame toward the camera, pushing into the
  blanket from below (the blanket rests on it and is carried, or caught inside).

Each backend's frames go through simulate.qc.FrameQC as the runner does; printed: frames
kept and the reason the segment ended, per scene and backend.
"""

from __future__ import annotations

import argparse

import numpy as np

from blanketgen.body.anny_model import AnnyBody
from blanketgen.config import BlanketGenConfig
from blanketgen.plugins import registered
from blanketgen.runner.demo import knee_bend_poses, look_at
from blanketgen.scene.placement import plan_scene
from blanketgen.simulate.base import BlanketInit, ClothJob, Collider
from blanketgen.simulate.qc import FrameQC
from blanketgen.simulate.registry import make_cloth

FRAMES = 14
SCENES = ("slide", "sink", "kick", "lift")


def reason_of(name: str, job: ClothJob, check: FrameQC) -> tuple[int, str]:
    """Frames the backend's blanket keeps under quality control, and why it stopped."""

    def on_frame(i: int, blankets: np.ndarray) -> bool:
        if check.check(i, blankets[0]) is None:
            return False
        check.commit()
        return True

    return len(make_cloth(name).simulate(job, on_frame)), check.reason


def scene_bodies(body_model: AnnyBody, scene: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(FRAMES, V, 3) vertices, faces, and the first frame's joints of a scene's body."""
    poses = knee_bend_poses(32)[10:11].repeat(FRAMES, 0)
    moving = np.maximum(np.arange(FRAMES) - 1, 0)  # frame 0 is the settled pose
    if scene == "kick":
        raised = 1 if poses[0, 3] < poses[0, 6] else 2  # the hip flexed more (more negative about X)
        poses[:, raised * 3] -= np.deg2rad(100.0) * np.clip(moving / 4.0, 0.0, 1.0)
    body = body_model.pose(poses, np.zeros(10), None, root_world=np.zeros((FRAMES, 3)))
    return body.vertices, body.faces, body.joints


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--step", type=float, default=0.15, help="slide: metres per frame")
    a = ap.parse_args()
    unknown = set(a.scenes.split(",")) - set(SCENES)
    if unknown:
        ap.error(f"--scenes: unknown {', '.join(sorted(unknown))}; allowed {', '.join(SCENES)}")
    body_model = AnnyBody()
    cfg = BlanketGenConfig().with_overrides(**{"cloth.grid_quads": 20, "schedule.settle_frames": 24})
    E = np.tile(look_at(np.array([0.0, 2.0, 0.45]), np.zeros(3), np.array([0.0, 0.0, 1.0])), (FRAMES, 1, 1))
    moving = np.maximum(np.arange(FRAMES) - 1, 0)[:, None, None]
    rows = []
    for scene in a.scenes.split(","):
        verts, faces, joints = scene_bodies(body_model, scene)
        plan = plan_scene(verts[:1], joints[:1], E[:1], cfg.scene, 20)
        direction = {"slide": a.step * plan.bed.axes[1], "sink": 0.1 * plan.normal, "lift": -0.1 * plan.normal}.get(
            scene
        )
        if direction is not None:
            verts = verts + moving * direction[None, None, :]
        verts = verts.astype(np.float32)
        job = ClothJob(
            (Collider(0, verts, faces),),
            (BlanketInit(0, plan.blanket_vertices, plan.blanket_quads, cfg.scene.blanket_size_m),),
            plan,
            cfg.cloth,
            cfg.schedule.settle_frames,
            fps=30.0,
        )
        for name in sorted(registered("cloth")):
            check = FrameQC(cfg.qc, cfg.cloth.blender.collision_distance_m, plan, [("person_0", verts, faces)])
            kept, reason = reason_of(name, job, check)
            rows.append((scene, name, kept, reason))
            print(f"{scene:6s} {name:8s} kept {kept:3d} of {FRAMES} frames, ended: {reason}", flush=True)
    print(
        "\n| scene | "
        + " | ".join(sorted(registered("cloth")))
        + " | same reason |\n|---|"
        + "---|" * (len(registered("cloth")) + 1)
    )
    for scene in dict.fromkeys(r[0] for r in rows):
        got = [(kept, reason) for s, _, kept, reason in rows if s == scene]
        cells = " | ".join(f"{reason} ({kept})" for kept, reason in got)
        print(f"| {scene} | {cells} | {'yes' if len({r for _, r in got}) == 1 else 'no'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
