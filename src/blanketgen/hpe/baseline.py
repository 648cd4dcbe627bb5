"""``blanketgen baseline``: an off-the-shelf 2D pose model on a BlanketGen output, run on
the augmented frames and on the original frame of each, scored by ``evaluate`` against the
same labels.

The two runs see the same people with the same ground truth; only the blanket differs. So
``hidden_by_blanket`` on the original frames means "the joints the blanket hides in the
augmented frame", seen without it: the gap between the two columns is what the blanket
costs the model. Each person is given to the model as its bbox (hpe.models.crop); a person
the model does not find counts as wrong at every keypoint (evaluate's NaN rule), and the
miss rate is reported.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.annotate.coco_results import result_entry
from blanketgen.annotate.formats import FORMATS
from blanketgen.annotate.people import FormatError
from blanketgen.atomic import write_json_atomic
from blanketgen.datasets.originals import OriginalsError, has_originals, read_original_frame
from blanketgen.hpe.models import PoseModel
from blanketgen.metrics.evaluate import evaluate
from blanketgen.metrics.ground_truth import GroundTruth, load_ground_truth

log = logging.getLogger(__name__)
VARIANTS = ("original", "augmented")


class BaselineError(ValueError):
    """An output the baseline cannot run on; the message names the file or the option."""


@dataclass
class Baseline:
    split: str
    model: str
    people: int
    images: int
    seconds: float
    missed: dict[str, int]  # variant -> people the model did not find
    results: dict[str, dict]  # variant -> evaluate's result
    files: list[Path]

    def summary(self) -> dict:
        return {
            "split": self.split,
            "model": self.model,
            "people": self.people,
            "images": self.images,
            "seconds": round(self.seconds, 2),
            "seconds_per_inference": round(self.seconds / max(2 * self.people, 1), 4),
            "miss_rate": {v: self.missed[v] / max(self.people, 1) for v in VARIANTS},
            "results": self.results,
        }


def source_root_of(out: Path, given: Path | None) -> Path:
    """``--source-root``, else the input root recorded in segments.json."""
    if given is not None:
        root = Path(given)
    else:
        fmt = FORMATS["segments"]
        try:
            recorded = fmt.read(fmt.file(out)).pw3d_root
        except FormatError as err:
            raise BaselineError(f"{err}; pass --source-root, the 3DPW root the output was made from") from None
        if not recorded:
            raise BaselineError(f"{fmt.file(out)} records no input root; pass --source-root")
        root = Path(recorded)
    if not has_originals(root):
        raise BaselineError(f"{root}: no imageFiles/ folder nor Fit3D videos (the original frames); pass --source-root")
    return root


def _read_rgb(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    try:
        img = Image.open(path).convert("RGB")
    except OSError as err:
        raise BaselineError(f"{path}: cannot read the frame ({err})") from None
    if size is not None and img.size != size:
        img = img.resize(
            size, Image.Resampling.LANCZOS
        )  # the original at the augmented frame's size, as runner.frames.load_frame
    return np.asarray(img)


def _original(source: Path, split: str, im: dict, size: tuple[int, int]) -> np.ndarray:
    """The image's original frame at ``size`` (datasets.originals: image files or a video)."""
    try:
        frame = read_original_frame(source, split, str(im["source_sequence"]), int(im["source_frame"]))
    except OriginalsError as err:
        raise BaselineError(str(err)) from None
    img = Image.fromarray(frame)
    return np.asarray(img.resize(size, Image.Resampling.LANCZOS) if img.size != size else img)


def run_baseline(
    out: Path,
    dest: Path,
    split: str,
    model: PoseModel,
    model_name: str,
    source_root: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Baseline:
    out, dest = Path(out), Path(dest)
    coco_path = FORMATS["coco_keypoints"].file(out, split)
    try:
        doc = FORMATS["coco_keypoints"].read(coco_path)
        gt = load_ground_truth(coco_path)
    except (FormatError, ValueError) as err:
        raise BaselineError(str(err)) from None
    source = source_root_of(out, source_root)
    anns = defaultdict(list)
    for a in doc.annotations:
        anns[a["image_id"]].append(a)
    t0 = time.perf_counter()
    found: dict[str, list[dict]] = {v: [] for v in VARIANTS}
    preds: dict[str, dict[int, np.ndarray]] = {v: {} for v in VARIANTS}
    for n, im in enumerate(doc.images):
        after = _read_rgb(out / "imageFiles" / im["file_name"])
        frames = {
            "augmented": after,
            "original": _original(source, split, im, (after.shape[1], after.shape[0])),
        }
        for a in anns[im["id"]]:
            row = _row(gt, im["id"], int(a.get("person_id", 0)))
            for variant, rgb in frames.items():
                kp = model(rgb, tuple(float(b) for b in a["bbox"]))  # type: ignore[arg-type]
                if kp is None:
                    preds[variant][row] = np.full((17, 2), np.nan)
                    continue
                kp = _checked(kp, model_name, im["file_name"], variant)
                found[variant].append(result_entry(im["id"], a.get("person_id", 0), kp))
                preds[variant][row] = kp[:, :2]
        if progress is not None:
            progress(n + 1, len(doc.images))
    seconds = time.perf_counter() - t0
    results = {v: evaluate(gt, preds[v]) for v in VARIANTS}
    fmt = FORMATS["coco_results"]
    files = []
    for v in VARIANTS:
        files.append(fmt.file(dest, f"{v}_{split}"))
        fmt.write(files[-1], found[v])
    run = Baseline(
        split,
        model_name,
        len(gt.ann_keys),
        len(doc.images),
        seconds,
        {v: len(gt.ann_keys) - len(found[v]) for v in VARIANTS},
        results,
        files,
    )
    write_json_atomic(dest / "baseline.json", run.summary())
    run.files += [dest / "baseline.json", plot(run, dest / "baseline.png")]
    return run


def _checked(kp: object, model: str, image: str, variant: str) -> np.ndarray:
    try:
        a = np.asarray(kp, dtype=np.float64)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (17, 3) or not np.isfinite(a).all():
        raise BaselineError(
            f"--model {model} on the {variant} frame of {image}: expected (17, 3) finite [x, y, score] "
            f"(COCO-17) or None, got shape {a.shape}" + ("" if a.shape != (17, 3) else " with NaN or inf")
        )
    return a


def _row(gt: GroundTruth, image_id: int, person_id: int) -> int:
    for r in gt.by_image.get(image_id, []):
        if gt.person_ids[r] == person_id:
            return r
    raise BaselineError(f"image {image_id}: person {person_id} is not in the ground truth")


def plot(run: Baseline, path: Path) -> Path:
    """PCK against the blanket-coverage bin, original vs augmented."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    bins = [k for k, v in run.results["augmented"]["coverage"].items() if v.get("joints")]
    for variant, colour in (("original", "#3b7dd8"), ("augmented", "#d8573b")):
        cov = run.results[variant]["coverage"]
        for key, style in (("pck@0.1", "o-"), ("pck@0.05", "s--")):
            ax.plot(bins, [cov[b][key] for b in bins], style, color=colour, label=f"{variant}, {key.upper()}")
    for i, b in enumerate(bins):
        ax.annotate(f"n={run.results['augmented']['coverage'][b]['people']}", (i, 0.02), ha="center", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("blanket coverage of the person's silhouette")
    ax.set_ylabel("PCK (fraction of bbox size)")
    ax.set_title(f"{run.model} on {run.split}: original vs BlanketGen frames")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def table_rows(result_by_variant: dict[str, dict]) -> list[dict]:
    """Rows (group, subset, joints, then per variant PCK@0.05 / PCK@0.1 / NME / missed)."""
    from blanketgen.metrics.outputs import flat_rows

    flats = {v: flat_rows(r) for v, r in result_by_variant.items()}
    rows = []
    for k, base in enumerate(flats["augmented"]):
        if base["group"] == "sequence":
            continue
        row = {"group": base["group"], "subset": base["subset"], "joints": base.get("joints", 0)}
        for v in VARIANTS:
            r = flats[v][k]
            row.update({f"{v} {m}": r.get(m) for m in ("pck@0.05", "pck@0.1", "nme")})
        rows.append(row)
    return rows
