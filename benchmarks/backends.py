"""`blender` against `fast` on the same scenes, one after the other in one process.

    .venv/bin/python benchmarks/backends.py OUT [--frames 6] [--size 1080x1920] [--scenes knee,standing]
        [--render-frames 2] [--samples 64]

Scenes: the demo's knee bend (anny, 60 Hz poses), and the two-subject standing scene of
standing_yield.py (upright SMPL people walking on the spot 1.8 m apart, 3 m from a camera
that follows them, both in view; landscape 16:9 as wide as --size's longer side, 1920 x 1080
at the default size). Each is augmented through
`--backend blender` (Blender cloth + Cycles) and `--backend fast` (newton VBD + raster) with
one worker. Printed per scene and path: seconds per written frame by stage and end to
end, peak resident memory while the path ran, and the gate figures: the distance between
the two paths' blankets (after settling, and over the motion), agreement of the
hidden-by-blanket labels, the 99th-percentile raw depth of blanket vertices inside a body
or the bed (segments.json's histograms: winding numbers for the bodies, the cuboid for the
bed), and the QC reasons. The renderer gates (alpha IoU, colour difference on the same blanket vertices)
come from render_backends.compare_renderers. The machine is noisy: read the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from blanketgen.body.factory import make_body_model
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.augment import Augmenter
from blanketgen.runner.demo import DEMO_SPLIT, make_demo_source
from blanketgen.testing.scenes import write_standing
from render_backends import compare_renderers

PATHS = {
    "blender": {"cloth.backend": "blender", "render.backend": "cycles"},
    "fast": {"cloth.backend": "newton", "render.backend": "raster"},
}


class PeakRss:
    """Peak resident memory of this process while the block runs (polled every 0.1 s)."""

    def __enter__(self) -> PeakRss:  # noqa: PYI034
        self.peak, self._stop = 0, threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()
        return self

    def _poll(self) -> None:
        page = os.sysconf("SC_PAGE_SIZE")
        while not self._stop.is_set():
            with open("/proc/self/statm") as f:
                self.peak = max(self.peak, int(f.read().split()[1]) * page)
            self._stop.wait(0.1)

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def make_scenes(out: Path, frames: int, wh: tuple[int, int], cfg: BlanketGenConfig, body, names: list[str]) -> dict:
    scenes = {}
    if "knee" in names:
        make_demo_source(
            out / "knee" / "source", frames, wh, cfg.with_overrides(**{"render.backend": "raster"}), body=body
        )
        scenes["knee"] = (out / "knee" / "source", DEMO_SPLIT)
    if "standing" in names:
        write_standing(out / "standing" / "source", frames, max(wh), split="train")
        scenes["standing"] = (out / "standing" / "source", "train")
    return scenes


def run_path(src: Path, dst: Path, split: str, path: str, base: BlanketGenConfig, body) -> dict:
    cfg = base.with_overrides(**PATHS[path])
    t = time.perf_counter()
    with PeakRss() as mem:
        result = Augmenter(cfg, body=body, workers=1).run(src, dst, (split,))
    wall = time.perf_counter() - t
    n = max(result.frames, 1)
    stages = {k: sec / n for k, sec in result.times.seconds.items()}
    return {
        "frames": result.frames,
        "wall_per_frame": wall / n,
        "stages_per_written_frame": stages,
        "peak_mb": mem.peak / 2**20,
    }


def _segments(out: Path) -> dict:
    return {
        (s["sequence"], s["person_id"], s["start"]): s
        for s in json.loads((out / "segments.json").read_text())["segments"]
    }


def _p99_mm(segs: dict) -> tuple[float, int]:
    hist: dict[int, int] = {}
    for s in segs.values():
        for d in s["penetration"].values():
            for k, n in d["histogram_0.1mm"].items():
                hist[int(k)] = hist.get(int(k), 0) + n
    total = sum(hist.values())
    if not total:
        return 0.0, 0
    keys = sorted(hist)
    cum = np.cumsum([hist[k] for k in keys])
    return (keys[int(np.searchsorted(cum, 0.99 * total))] + 1) * 0.1, total


def _labels(out: Path) -> dict:
    labels = {}
    for f in (out / "json").glob("3DPW_*.json"):
        d = json.loads(f.read_text())
        images = {im["id"]: im for im in d["images"]}
        for a in d["annotations"]:
            im = images[a["image_id"]]
            labels[(im["video"], im["source_frame"], a["person_id"])] = (
                np.array(a["smpl_joint_hidden_by_blanket"]),
                np.array(a["smpl_joint_in_image"]),
            )
    return labels


def label_agreement(want: dict, got: dict) -> np.ndarray:
    """Per joint in the image (as ``want`` has it), whether the two runs' hidden-by-blanket
    labels agree, over the people and frames both runs wrote."""
    parts = [(want[k][0] == got[k][0])[want[k][1].astype(bool)] for k in sorted(set(want) & set(got))]
    return np.concatenate(parts) if parts else np.zeros(0, bool)


def compare(blender: Path, fast: Path) -> dict:
    a, b = _segments(blender), _segments(fast)
    settled, motion = [], []
    for key in sorted(set(a) & set(b)):
        x = np.load(blender / "work" / a[key]["task_id"] / "blanket.npy")
        y = np.load(fast / "work" / b[key]["task_id"] / "blanket.npy")
        n = min(len(x), len(y))
        if n:
            d = np.linalg.norm(x[:n] - y[:n], axis=-1)
            settled.append(d[0].ravel())
            motion.append(d.ravel())
    joined = label_agreement(_labels(blender), _labels(fast))
    out = {
        "distance_cm": {},
        "labels_agree": float(joined.mean()) if len(joined) else None,
        "joints_compared": len(joined),
    }
    for name, ds in (("after_settling", settled), ("over_motion", motion)):
        if ds:
            d = np.concatenate(ds) * 100
            out["distance_cm"][name] = {"mean": float(d.mean()), "p95": float(np.percentile(d, 95))}
    for path, segs in (("blender", a), ("fast", b)):
        p99, count = _p99_mm(segs)
        out[f"{path}_p99_inside_mm"], out[f"{path}_inside_vertex_frames"] = p99, count
        out[f"{path}_reasons"] = sorted({r for s in segs.values() for r in s["reasons"].values()})
        out[f"{path}_frames_kept"] = sum(s["frames"] for s in segs.values())
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--frames", type=int, default=6, help="video frames per scene (plus the settling frames)")
    ap.add_argument("--size", default="1080x1920", help="width x height")
    ap.add_argument("--scenes", default="knee,standing")
    ap.add_argument("--samples", type=int, default=64, help="Cycles samples (the default config's)")
    ap.add_argument("--render-frames", type=int, default=2, help="frames for the renderer gates (0: skip)")
    args = ap.parse_args()
    if args.out.exists() and any(args.out.iterdir()):
        sys.exit(f"{args.out} is not empty; give an empty or new folder")
    W, H = (int(v) for v in args.size.split("x"))
    base = BlanketGenConfig().with_overrides(**{"render.samples": args.samples})
    body = make_body_model(base.body_model, base.smpl_dir)
    scenes = make_scenes(args.out, args.frames, (W, H), base, body, args.scenes.split(","))
    report: dict = {"size": [W, H], "frames": args.frames, "scenes": {}}
    for name, (src, split) in scenes.items():
        runs = {path: run_path(src, args.out / name / path, split, path, base, body) for path in PATHS}
        gates = compare(args.out / name / "blender", args.out / name / "fast")
        report["scenes"][name] = {"runs": runs, "gates": gates}
        print(f"\n== {name} ({W}x{H}, {args.frames} frames) ==")
        stages = sorted(
            set(runs["blender"]["stages_per_written_frame"]) | set(runs["fast"]["stages_per_written_frame"])
        )
        print(f"{'stage (s per written frame)':30s} {'blender':>8s} {'fast':>8s} {'ratio':>7s}")
        for st in stages + ["end to end"]:
            s = (
                runs["blender"]["wall_per_frame"]
                if st == "end to end"
                else runs["blender"]["stages_per_written_frame"].get(st, 0.0)
            )
            f = (
                runs["fast"]["wall_per_frame"]
                if st == "end to end"
                else runs["fast"]["stages_per_written_frame"].get(st, 0.0)
            )
            print(f"{st:30s} {s:8.2f} {f:8.2f} {s / f if f else float('nan'):7.1f}")
        print(f"{'frames written':30s} {runs['blender']['frames']:8d} {runs['fast']['frames']:8d}")
        print(f"{'peak memory (MB)':30s} {runs['blender']['peak_mb']:8.0f} {runs['fast']['peak_mb']:8.0f}")
        print(json.dumps(gates, indent=1))
    if args.render_frames:
        rows = compare_renderers(args.render_frames, W, H, args.samples)
        report["renderer_gates"] = rows
        for r in rows:
            print(
                f"renderer gate {r['mode']}: IoU {r['iou']:.4f} (>= 0.97), colour diff {np.round(r['colour_diff'], 3).tolist()} "
                f"(<= 0.10), cycles {r['cycles_s']:.2f} s/f, raster {r['raster_s']:.2f} s/f"
            )
    (args.out / "backends.json").write_text(json.dumps(report, indent=1))
    print(f"\nwritten: {args.out / 'backends.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
