"""One simulation for a Fit3D subject-action's cameras against one per camera, in one process.

    .venv/bin/python benchmarks/fit3d_views.py [--frames 12] [--cameras 4] [--backend fast]

Writes the tests' Fit3D-layout fixture (blanketgen.testing.fit3d: a standing person, cameras
spread over 70 degrees in front of them, a strong lens) and augments it twice: each camera as
its own sequence (its camera json, as ``--cameras`` with one camera does), then the cameras
as one scene (``augment --dataset fit3d``'s default). A warm-up run first builds anny and
compiles the solver. Prints the cloth stage's seconds of both and their ratio, the run's
wall time, how many frames each wrote and simulated (settling included). The machine is
noisy: compare the ratio.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.fit3d import fit3d_paths, group_path
from blanketgen.runner.augment import Augmenter
from blanketgen.testing.fit3d import write_fit3d

NAMES = ("50591643", "58860488", "60457274", "65906101")


def run(cfg: BlanketGenConfig, root: Path, out: Path, items: list[tuple[str, Path]]) -> tuple[float, float, int, int]:
    """(cloth seconds, wall seconds, frames written, frames simulated, settling included) of one augment run."""
    t = time.perf_counter()
    result = Augmenter(cfg).run(root, out, ("train",), None, items)
    times = result.times
    return times.seconds.get("simulate", 0.0), time.perf_counter() - t, result.frames, times.frames.get("simulate", 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--cameras", type=int, default=4, choices=range(2, 5))
    ap.add_argument("--backend", default="fast", choices=("fast", "blender"))
    args = ap.parse_args()
    backends = {"fast": ("newton", "raster"), "blender": ("blender", "cycles")}[args.backend]
    cfg = BlanketGenConfig().with_overrides(
        **{"cloth.backend": backends[0], "render.backend": backends[1], "render.samples": 4}
    )
    cams = {name: -35.0 + 70.0 * k / (args.cameras - 1) for k, name in enumerate(NAMES[: args.cameras])}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "fit3d"
        write_fit3d(root, args.frames, cams)
        one = [("train", fit3d_paths(root, "train", "s03", "squat", c)["camera"]) for c in cams]
        run(cfg.with_overrides(max_frames=2), root, Path(tmp) / "warm", one[:1])
        each = run(cfg, root, Path(tmp) / "each", one)
        shared = run(cfg, root, Path(tmp) / "shared", [("train", group_path(root, "train", "s03", "squat", cams))])
    print(f"{args.cameras} cameras x {args.frames} frames, {args.backend} backend")
    print(f"{'':22s}{'cloth s':>10s}{'wall s':>10s}{'written':>9s}{'simulated':>11s}")
    for label, (cloth, wall, frames, simulated) in (("one per camera", each), ("one for all cameras", shared)):
        print(f"{label:22s}{cloth:10.1f}{wall:10.1f}{frames:9d}{simulated:11d}")
    print(f"cloth time, one per camera / one for all: {each[0] / max(shared[0], 1e-9):.2f}x")
    print(f"wall time,  one per camera / one for all: {each[1] / max(shared[1], 1e-9):.2f}x")


if __name__ == "__main__":
    main()
