"""COCO keypoint results: what a 2D pose model found, as ``COCOeval`` and ``evaluate`` read
it. One entry per person found: ``image_id``, ``category_id`` 1, ``keypoints``
``[x, y, score] x 17`` (pixels of the image the json's ``file_name`` names), ``score`` (the
mean keypoint score) and, beyond COCO, ``person_id`` (the annotated person it was run for,
so no matching by distance is needed). A person the model did not find has no entry, as in
COCO's own results files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from blanketgen.annotate.people import FormatError, read_json
from blanketgen.atomic import write_json_atomic


def result_entry(image_id: int, person_id: int, keypoints: np.ndarray) -> dict:
    """(17, 3) [x, y, score] -> one results entry."""
    kp = np.asarray(keypoints, dtype=np.float64).reshape(17, 3)
    return {
        "image_id": int(image_id),
        "category_id": 1,
        "person_id": int(person_id),
        "keypoints": [round(float(v), 3) for v in kp.reshape(-1)],
        "score": round(float(kp[:, 2].mean()), 4),
    }


def write(path: Path, results: list[dict]) -> None:
    write_json_atomic(path, results)


def read(path: Path) -> list[dict]:
    data = read_json(path)
    if not isinstance(data, list):
        raise FormatError(f"{path}: not a COCO results json (needs a list of detections)")
    for n, e in enumerate(data):
        if not isinstance(e, dict) or "image_id" not in e or len(e.get("keypoints", ())) != 51:
            raise FormatError(f"{path}: entry {n} is not a COCO keypoint result (needs image_id and 17 x 3 keypoints)")
    return data
