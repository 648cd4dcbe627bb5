"""How good `annotate prior` is on synth recordings with exact ground truth, and how many
corrections it leaves to a person.

    PYTHONPATH=src .venv/bin/python benchmarks/annotation_accuracy.py SYNTH [SYNTH ...] [--model blazepose] [--every 5]

Each SYNTH is a finished ``blanketgen synth`` folder with BIPs off, half and full of the same
movements and one participant, e.g.

    blanketgen synth --out SYNTH --movements 4 --bip off,full,half --timings 3 --bpm 60-120 \\
        --size 256x144 --backend fast --config cfg.yaml   # cfg: cloth.grid_quads 24, schedule.settle_frames 10

Every half- and full-blanket recording (its augmented frames) is annotated with its BIP off
recording of the same movement as the twin (another repetition at another tempo), three ways:
the model alone, the model plus flow, the model plus flow plus the twin (which also gives the
model the person's box, from where the twin's joints are: what ``annotate prior --twin`` does). Scored: PCK@0.05 of
the box (the ground truth's, max side, as ``evaluate``) on the joints the blanket covers and
on all. Then a simulated annotator goes through the frames every K: on each, it drags the
joint that is furthest from the truth onto it (a keyframe, then flow re-carries it up to the
neighbouring keyframes, as the correction page does), until PCK@0.05 >= 0.95 on all joints of
the recording; a pass that corrects nothing halves K. Printed: a markdown table, corrections
and the time they take at 3 s each.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from blanketgen.hpe.models import load_model
from blanketgen.labelling.flow import repropagate
from blanketgen.labelling.prior import THRESHOLD, detect, make_prior
from blanketgen.labelling.recording import Recording
from blanketgen.labelling.store import AnnotationStore, Keypoint, Source
from blanketgen.labelling.twin import Tempo, person_box, tempo_index

PCK = 0.05
GOAL = 0.95
SECONDS_PER_CORRECTION = 3.0
PRIORS = ("model", "model + flow", "model + flow + twin")


@dataclass
class Truth:
    xy: np.ndarray  # (T, 17, 2) px
    labelled: np.ndarray  # (T, 17) bool: in the image (v > 0)
    covered: np.ndarray  # (T, 17) bool: hidden by the blanket
    scale: np.ndarray  # (T,) the box's max side, px


def truth_of(synth: Path, name: str, frames: int) -> tuple[Truth, Path]:
    """The covered recording's ground truth from synth's COCO json, and its frames' folder."""
    coco = json.loads(next((synth / "augmented" / "json").glob("coco_keypoints_*.json")).read_text())
    anns = {a["image_id"]: a for a in coco["annotations"]}
    xy, labelled = np.full((frames, 17, 2), np.nan), np.zeros((frames, 17), bool)
    covered, scale = np.zeros((frames, 17), bool), np.ones(frames)
    folder = None
    for im in coco["images"]:
        if im["source_sequence"] != name:
            continue
        f, a = im["source_frame"], anns[im["id"]]
        kp = np.asarray(a["keypoints"], float).reshape(17, 3)
        xy[f], labelled[f] = kp[:, :2], kp[:, 2] > 0
        covered[f] = [j in a["hidden_by_blanket"] for j in coco["categories"][0]["keypoints"]]
        scale[f] = max(a["bbox"][2], a["bbox"][3], 1.0)
        folder = (synth / "augmented" / "imageFiles" / im["file_name"]).parent
    assert folder is not None, f"{synth}: no augmented frames of {name}"
    return Truth(xy, labelled, covered, scale), folder


def pck(xy: np.ndarray, t: Truth, mask: np.ndarray | None = None) -> float:
    ok = np.linalg.norm(xy - t.xy, axis=2) <= PCK * t.scale[:, None]
    sel = t.labelled if mask is None else t.labelled & mask
    return float(ok[sel].mean()) if sel.any() else float("nan")


def simulate(store: AnnotationStore, rec: Recording, t: Truth, every: int) -> int:
    """The simulated annotator (the module doc) -> corrections made."""
    frames = store.frames
    corrections, step = 0, every
    while pck(store.points().xy, t) < GOAL:
        fixed = 0
        for f in range(0, frames, step):
            p = store.points(range(f, f + 1))
            err = np.where(t.labelled[f], np.linalg.norm(p.xy[0] - t.xy[f], axis=1) / t.scale[f], 0.0)
            j = int(err.argmax())
            if err[j] <= PCK:
                continue
            x, y = t.xy[f, j]
            store.edit([Keypoint(f, j, float(x), float(y), 1.0, Source.MANUAL, bool(t.covered[f, j]))])
            repropagate(store, rec, f, j)
            corrections, fixed = corrections + 1, fixed + 1
            if pck(store.points().xy, t) >= GOAL:
                return corrections
        if not fixed:
            step = max(1, step // 2)
    return corrections


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("synth", type=Path, nargs="+", help="finished blanketgen synth folders")
    ap.add_argument("--model", default="blazepose")
    ap.add_argument("--every", type=int, default=5, help="K: the annotator's first pass visits every K-th frame")
    args = ap.parse_args()
    model = load_model(args.model)
    rows, totals = [], {p: 0 for p in PRIORS}
    t0 = time.perf_counter()
    for synth in args.synth:
        plan = json.loads((synth / "recordings.json").read_text())
        for name, m in plan.items():
            if m["bip"] == "off":
                continue
            twin_name = next(
                n
                for n, o in plan.items()
                if o["bip"] == "off"
                and o["movement"] == m["movement"]
                and o["participant"]["code"] == m["participant"]["code"]
            )
            twin = Recording.open(synth / "source" / "imageFiles" / twin_name)
            n_frames = len(list((synth / "source" / "imageFiles" / name).glob("*.jpg")))
            truth, folder = truth_of(synth, name, n_frames)
            rec = Recording.open(folder)
            assert len(rec) == n_frames, f"{folder}: {len(rec)} frames, the twin render has {n_frames}"
            xy, conf = detect(rec, model, args.model)
            twin_xy, twin_conf = detect(twin, model, args.model)
            box = person_box(twin_xy, twin_conf, THRESHOLD, rec.size)
            boxed_xy, boxed_conf = detect(rec, model, args.model, box=box)  # as annotate prior --twin does
            tempo = (Tempo(m["bpm"]), Tempo(plan[twin_name]["bpm"]))
            priors = {
                PRIORS[0]: make_prior(rec, xy, conf, flow=False),
                PRIORS[1]: make_prior(rec, xy, conf),
                PRIORS[2]: make_prior(rec, boxed_xy, boxed_conf, (twin_xy, twin_conf, twin.fps), tempo),
            }
            facts = priors[PRIORS[2]].facts
            want = tempo_index(len(rec), rec.fps, tempo[0], twin.fps, tempo[1])
            align_err = float(np.abs(np.asarray(facts["twin_frames"]) - np.clip(want, 0, len(twin) - 1)).mean())
            row = {
                "recording": name,
                "movement": m["movement_name"],
                "bip": m["bip"],
                "frames": len(rec),
                "covered": int((truth.covered & truth.labelled).sum()),
                "alignment": f"{facts['alignment']} ({align_err:.1f} frames off)",
            }
            for label, prior in priors.items():
                row[f"pck covered: {label}"] = pck(prior.points.xy, truth, truth.covered)
                row[f"pck all: {label}"] = pck(prior.points.xy, truth)
                with tempfile.TemporaryDirectory() as tmp:
                    meta = {"recording": str(folder), "frames": len(rec), "width": 0, "height": 0, "fps": rec.fps}
                    with AnnotationStore.create(Path(tmp) / "a.sqlite", meta) as store:
                        store.write_points(prior.points)
                        n = simulate(store, rec, truth, args.every)
                row[f"corrections: {label}"] = n
                totals[label] += n
            rows.append(row)
            print(json.dumps(row), flush=True)
    print(f"\n{len(rows)} recordings, model {args.model}, K = {args.every}, {time.perf_counter() - t0:.0f} s\n")
    print(
        "| recording | blanket | frames | twin alignment | PCK@0.05 covered joints: model / +flow / +twin "
        "| all joints | corrections to 0.95: model / +flow / +twin |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        pcks = {key: " / ".join(f"{r[f'{key}: {p}']:.2f}" for p in PRIORS) for key in ("pck covered", "pck all")}
        c = " / ".join(str(r[f"corrections: {p}"]) for p in PRIORS)
        print(
            f"| {r['movement']} | {r['bip']} | {r['frames']} | {r['alignment']} | {pcks['pck covered']} "
            f"| {pcks['pck all']} | {c} |"
        )
    mins = " / ".join(f"{totals[p]} ({totals[p] * SECONDS_PER_CORRECTION / 60:.1f} min)" for p in PRIORS)
    print(f"| **total** | | {sum(r['frames'] for r in rows)} | | | | {mins} |")
    ratio = totals[PRIORS[2]] / max(totals[PRIORS[0]], 1)
    print(
        f"\ncorrections, full prior with twin / model alone: {ratio:.2f} (goal <= 0.5: {'met' if ratio <= 0.5 else 'missed'})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
