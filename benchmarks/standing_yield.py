"""Yield on standing subjects: how many subject-frames with a valid camera
each cloth backend keeps, and why the others were cut.

    .venv/bin/python benchmarks/standing_yield.py OUT [--frames 40] [--swing 0.5] [--knee RAD] [--camera follow|circle]
        [--backends blender,fast] [--config C]

The scene: the tests' 3DPW-format fixture with two subjects in a T-pose walking on the spot
(hips swinging +-swing rad at 1 Hz in antiphase, knees bending to --knee rad, 1.5 x swing
unless given, and elbows bending; blanketgen.testing.scenes), 1.8 m apart and 3 m from the camera. ``follow``: the camera follows
them, both in view throughout, at 480 x 270. ``circle``: the fixture's own camera:
it turns 5 degrees and steps 10 cm a frame, circling
them by 200 degrees in 40 frames at 96 x 128 (portrait), passing 0.9 m from the second
person, who is out of the picture from about frame 3 to 27. The dissertation's share on 3DPW
was 72 % of frames with a valid camera. Each backend augments the same source in this process,
one after the other; the report's reasons and the raw penetration are printed per backend.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.cli import main as cli
from blanketgen.datasets.pw3d import read_sequence
from blanketgen.testing.scenes import write_circling, write_standing

DISSERTATION_SHARE = 0.72
MIN_JOINTS_SHOWN = 6


def in_picture(src: Path) -> dict[tuple[int, int], bool]:
    """(subject, frame) -> whether the person shows: at least MIN_JOINTS_SHOWN of the
    sequence's 24 joints (its jointPositions, by its own cameras) fall inside the image, in
    front of the camera; 3DPW gives poses2D only where 6 joints were detected."""
    seq = read_sequence(next((src / "sequenceFiles").glob("*/*.pkl")))
    width, height = Image.open(next((src / "imageFiles").glob("*/image_00000.jpg"))).size
    K = np.asarray(seq.cameras.K[0], dtype=np.float64)
    shown = {}
    for p, joints in enumerate(sb.joints_world for sb in seq.subjects if sb.joints_world is not None):
        for f, (E, J) in enumerate(zip(seq.cameras.extrinsics, joints.reshape(-1, 24, 3), strict=True)):
            X = J @ E[:3, :3].T + E[:3, 3]
            front = X[:, 2] > 0.05
            uv = X[:, :2] / np.where(front, X[:, 2], 1.0)[:, None] * K[[0, 1], [0, 1]] + K[:2, 2]
            inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)
            shown[(p, f)] = int(inside.sum()) >= MIN_JOINTS_SHOWN
    return shown


def run(
    out: Path,
    frames: int,
    swing: float,
    backends: list[str],
    extra: list[str],
    camera: str = "follow",
    knee: float | None = None,
) -> int:
    src = out / "source"
    params = {
        "frames": frames,
        "swing": swing,
        **({"camera": camera} if camera != "follow" else {}),
        **({"knee": knee} if knee is not None else {}),
    }
    if src.exists():  # a second run over the same folder reuses the source (and resumes finished backends)
        made = json.loads((src / "params.json").read_text()) if (src / "params.json").exists() else None
        if made != params:
            sys.exit(f"{src} was made with {made}, not {params}: give another OUT")
    else:
        if camera == "circle":
            if knee is not None:
                sys.exit("--knee is for the follow camera's scene")
            write_circling(src, frames, swing)
        else:
            write_standing(src, frames, 480, swing, knee=knee)
        (src / "params.json").write_text(json.dumps(params))
    shown = in_picture(src)
    total = 2 * frames
    rows = []
    for backend in backends:
        dst = out / backend
        t = time.perf_counter()
        rc = cli(["augment", "--pw3d-root", str(src), "--out", str(dst), "--backend", backend, "--quiet", *extra])
        wall = time.perf_counter() - t
        if rc != 0:
            print(f"{backend}: augment failed ({rc})")
            return rc
        rep = json.loads((dst / "report.json").read_text())
        segs = json.loads((dst / "segments.json").read_text())["segments"]
        kept = sum(s["frames"] for s in segs)
        kept_shown = sum(
            shown.get((s["person_id"], f), False) for s in segs for f in range(s["start"], s["start"] + s["frames"])
        )
        ended = {k: v for k, v in rep["totals"].get("ended_by", {}).items() if v}
        dropped = {k: v for k, v in rep["totals"].get("dropped", {}).items() if v}
        pen = [s.get("penetration", {}) for s in segs]
        worst = max((c.get("max_mm") or 0.0 for p in pen for c in p.values() if isinstance(c, dict)), default=0.0)
        rows.append((backend, kept, kept_shown, ended, dropped, worst, wall))
    print(
        f"\nstanding scene, camera {camera}: 2 subjects x {frames} frames = {total} subject-frames with a valid camera; the dissertation's share {DISSERTATION_SHARE:.0%}"
    )
    n_shown = sum(shown.values())
    print(f"of which {n_shown} show the person in the picture (at least {MIN_JOINTS_SHOWN} of 24 joints in the image)")
    for backend, kept, kept_shown, ended, dropped, worst, wall in rows:
        print(
            f"{backend:>5}: kept {kept}/{total} ({kept / total:.0%}, goal >= {DISSERTATION_SHARE:.0%}: {'met' if kept / total >= DISSERTATION_SHARE else 'not met'}); "
            f"of those in the picture {kept_shown}/{n_shown} ({kept_shown / max(n_shown, 1):.0%}); segments ended by {ended}; frames dropped {dropped}; raw penetration max {worst:.1f} mm; {wall:.0f} s"
        )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--swing", type=float, default=0.5)
    ap.add_argument("--knee", type=float, help="the knees' peak bend, rad (default 1.5 x swing)")
    ap.add_argument("--camera", choices=("follow", "circle"), default="follow")
    ap.add_argument("--backends", default="blender,fast")
    ap.add_argument("--config", type=Path, help="a config for every backend's augment (for example qc thresholds)")
    a = ap.parse_args()
    return run(
        a.out,
        a.frames,
        a.swing,
        a.backends.split(","),
        ["--config", str(a.config)] if a.config else [],
        a.camera,
        a.knee,
    )


if __name__ == "__main__":
    sys.exit(main())
