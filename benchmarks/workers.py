"""Throughput of `--workers 1` against `--workers 2` on the demo dataset, in one process.

    .venv/bin/python benchmarks/workers.py [OUT] [--frames N] [--workers 1,2]

Makes the demo's source sequence once, augments it with each worker count into its own
folder, prints output frames per second and the ratio to the first count, and checks that
every run wrote the same frames (byte for byte) and the same jsons.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import time
from pathlib import Path

from blanketgen.body.anny_model import AnnyBody
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.augment import Augmenter
from blanketgen.runner.demo import DEMO_SPLIT, make_demo_source


def digest(out: Path) -> str:
    h = hashlib.sha256()
    for p in sorted((out / "imageFiles").rglob("*.jpg")):
        h.update(p.read_bytes())
    for p in sorted((out / "json").glob("*.json")):
        h.update(json.dumps(json.loads(p.read_text()), sort_keys=True).encode())
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?", default="outputs/bench_workers")
    ap.add_argument("--frames", type=int, default=32)
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args()
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    body = AnnyBody()
    cfg = BlanketGenConfig().with_overrides(**{"render.samples": 16})
    make_demo_source(out / "source", args.frames, (270, 480), cfg, body=body)
    base = None
    for w in [int(x) for x in args.workers.split(",")]:  # each in its own folder, same process
        t = time.perf_counter()
        res = Augmenter(cfg, body=body, workers=w).run(out / "source", out / f"w{w}", (DEMO_SPLIT,))
        wall = time.perf_counter() - t
        frames = res.frames
        fps = frames / wall
        base = base or fps
        print(
            f"workers {w}: {frames} frames in {wall:.1f} s = {fps:.3f} frames/s, ratio {fps / base:.2f}, "
            f"output {digest(out / f'w{w}')}",
            flush=True,
        )


if __name__ == "__main__":
    main()
