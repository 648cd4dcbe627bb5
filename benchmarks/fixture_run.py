"""Kept/dropped figures and seconds per frame on the two-subject fixture.

    .venv/bin/python benchmarks/fixture_run.py /tmp/bench

Writes the tests' 3DPW-format fixture (two standing subjects, 30 frames, a 2-frame and an
8-frame camera gap), augments it at 135x240 with 8 samples, and prints the run report.
"""

import sys
import time
from pathlib import Path

from blanketgen.cli import main
from blanketgen.testing.scenes import write_fixture


def run(base: Path) -> int:
    root, out = base / "pw3d", base / "out"
    write_fixture(
        root, n_frames=30, size=(135, 240), subjects=2, valid=[1] * 10 + [0] * 2 + [1] * 6 + [0] * 8 + [1] * 4
    )
    cfg = base / "config.yaml"
    cfg.write_text("render:\n  samples: 8\n")
    t = time.perf_counter()
    rc = main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg)])
    print(f"wall {time.perf_counter() - t:.0f} s")
    return rc


if __name__ == "__main__":
    base = Path(sys.argv[1] if len(sys.argv) > 1 else "outputs/bench_fixture")
    if base.exists() and any(base.iterdir()):
        sys.exit(f"{base} is not empty; give an empty or new folder")
    sys.exit(run(base))
