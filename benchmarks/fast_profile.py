"""Where the fast path's simulate stage goes: the demo's knee bend augmented on `fast` under
cProfile, in one process.

    .venv/bin/python benchmarks/fast_profile.py OUT [--frames 6] [--size 270x480]

Makes the demo's source (anny's knee bend, --frames video frames; the cloth does not depend
on the frame size) in OUT/source, augments it with one worker on newton + raster into OUT/fast,
and prints each part's share of the simulate stage: newton's solver steps (settling
included), importing newton, building its model, and quality control (FrameQC.check).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
from pathlib import Path

from blanketgen.body.factory import make_body_model
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.augment import Augmenter
from blanketgen.runner.demo import DEMO_SPLIT, make_demo_source

# (file ending, function) of each part, as cProfile names them.
PARTS = {
    "newton's solver steps": ("solvers/vbd/solver_vbd.py", "step"),
    "importing newton": ("newton/__init__.py", "<module>"),
    "building newton's model": ("blanketgen/newton/worlds.py", "__init__"),
    "quality control": ("blanketgen/simulate/qc.py", "check"),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--size", default="270x480", help="width x height")
    a = ap.parse_args()
    if a.out.exists() and any(a.out.iterdir()):
        sys.exit(f"{a.out} is not empty; give an empty or new folder")
    W, H = (int(v) for v in a.size.split("x"))
    base = BlanketGenConfig()
    body = make_body_model(base.body_model, base.smpl_dir)
    make_demo_source(a.out / "source", a.frames, (W, H), base.with_overrides(**{"render.backend": "raster"}), body=body)
    cfg = base.with_overrides(**{"cloth.backend": "newton", "render.backend": "raster"})
    profile = cProfile.Profile()
    profile.enable()
    result = Augmenter(cfg, body=body, workers=1).run(a.out / "source", a.out / "fast", (DEMO_SPLIT,))
    profile.disable()
    simulate = result.times.seconds["simulate"]
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    print(f"simulate stage: {simulate:.1f} s for {result.frames} written frames")
    for part, (ending, function) in PARTS.items():
        seconds = sum(v[3] for (f, _, n), v in stats.items() if f.endswith(ending) and n == function)
        print(f"  {part:24s} {seconds:6.2f} s  {100 * seconds / simulate:5.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
