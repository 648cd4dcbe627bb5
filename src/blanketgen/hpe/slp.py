"""``blanketgen baseline --dataset slp``: a 2D pose model on SLP's real blankets, scored per
cover condition (metrics.slp).

Each frame is given to the model with the label's joints' bounding box (the model's own crop,
e.g. hpe.models.crop, enlarges it). What the model returns is written as a predictions file
``evaluate --dataset slp`` reads, so the two commands score the same way.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from blanketgen.atomic import write_json_atomic
from blanketgen.datasets.slp import Sample, read_image
from blanketgen.hpe.baseline import _checked
from blanketgen.hpe.models import PoseModel
from blanketgen.metrics.slp import coco_to_lsp, joints_box, score

PREDICTIONS = "slp_predictions.json"
TABLE = "slp_baseline.json"


def run_slp_baseline(
    samples: list[Sample],
    dest: Path,
    model: PoseModel,
    model_name: str,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[dict, list[Path]]:
    """Run the model on every sample -> (the table, the files written in ``dest``)."""
    dest = Path(dest)
    entries, preds = [], {}
    t0 = time.perf_counter()
    for n, s in enumerate(samples):
        kp = model(read_image(s.image), joints_box(s.joints))
        if kp is not None:
            kp = _checked(kp, model_name, s.key, s.condition)
            preds[s.key] = coco_to_lsp(kp)
            entries.append(
                {
                    "image_id": s.key,
                    "category_id": 1,
                    "keypoints": [round(float(v), 3) for v in kp.reshape(-1)],
                    "score": round(float(kp[:, 2].mean()), 4),
                }
            )
        if progress is not None:
            progress(n + 1, len(samples))
    seconds = time.perf_counter() - t0
    table = {"dataset": "slp", "model": model_name, **score(samples, preds)}
    table["seconds"] = round(seconds, 2)
    table["seconds_per_inference"] = round(seconds / max(len(samples), 1), 4)
    files = [dest / PREDICTIONS, dest / TABLE]
    write_json_atomic(files[0], entries)
    write_json_atomic(files[1], table)
    return table, files
