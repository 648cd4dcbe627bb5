"""How far `fast` labels agree with `blender` ones, per newton friction (the label gate).

    .venv/bin/python benchmarks/fast_labels.py BENCH [--scenes knee,standing] [--mu 2,0.5,0.25]
        [--set cloth.newton.contact_ke=2e5 ...]

BENCH is a finished ``benchmarks/backends.py`` folder: its ``<scene>/source`` and
``<scene>/blender`` runs are reused. Each scene is augmented again through `fast` with
``cloth.friction`` (the Coulomb mu) set to each value given, into ``BENCH/<scene>/fast_mu<mu>``
(emptied first), and compared joint by joint with the blender run's
hidden-by-blanket labels (joints in the image only). Also printed: the mean blanket
coverage of the covered people, the blender run's beside it.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from backends import PATHS, _labels, label_agreement
from blanketgen.body.factory import make_body_model
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.augment import Augmenter


def coverage(out: Path) -> float:
    covs = [
        im["blanket_coverage"]
        for f in (out / "json").glob("3DPW_*.json")
        for im in json.loads(f.read_text())["images"]
        if im["blanket_coverage"] is not None
    ]
    return float(np.mean(covs)) if covs else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench", type=Path)
    ap.add_argument("--scenes", default="knee,standing")
    ap.add_argument("--mu", default="2,0.5,0.25", help="Coulomb friction values to try")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a config override for every fast run (repeatable), e.g. cloth.newton.contact_ke=2e5",
    )
    args = ap.parse_args()
    sets = dict(kv.split("=", 1) for kv in args.set)
    base = BlanketGenConfig().with_overrides(
        **PATHS["fast"], **sets
    )  # at the sources' own size, as backends.py ran blender
    tag = "".join(f"_{k.rsplit('.', 1)[-1]}{v}" for k, v in sets.items())
    body = make_body_model(base.body_model, base.smpl_dir)
    print(f"{'scene':10s} {'mu':>6s} {'agree':>7s} {'joints':>7s} {'coverage':>9s} {'blender coverage':>16s}")
    for scene in args.scenes.split(","):
        ref = args.bench / scene / "blender"
        split = json.loads((ref / "segments.json").read_text())["segments"][0]["split"]
        want = _labels(ref)
        for mu in (float(v) for v in args.mu.split(",")):
            out = args.bench / scene / f"fast_mu{mu:g}{tag}"
            shutil.rmtree(out, ignore_errors=True)
            Augmenter(base.with_overrides(**{"cloth.friction": mu}), body=body, workers=1).run(
                args.bench / scene / "source", out, (split,)
            )
            agree = label_agreement(want, _labels(out))
            print(
                f"{scene:10s} {mu:6g} {agree.mean():7.3f} {len(agree):7d} {coverage(out):9.3f} {coverage(ref):16.3f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
