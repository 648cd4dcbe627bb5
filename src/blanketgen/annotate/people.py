"""One annotated person as evaluate sees it, whichever of our jsons it came from: the
formats' readers build these, so evaluate looks no json key up itself. (preview loads the
COCO json through its reader too, but draws COCO's own fields: masks, keypoints.)"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class FormatError(ValueError):
    """A file that is not the format it should be; the message names the file and entry."""


@dataclass(frozen=True)
class LabelledPerson:
    """Label arrays run over ``label_joints`` (SMPL's 24 joints in the HybrIK json, COCO's
    17 keypoints in the COCO json); v in {0, 1, 2} as in COCO."""

    image_id: int
    annotation_id: int
    person_id: int
    sequence: str  # the source video (the generated video's original)
    file_name: str  # the image, relative to the json's image root
    label_joints: tuple[str, ...]
    visibility: np.ndarray  # (J,) int
    hidden_by_blanket: np.ndarray  # (J,) bool
    hidden_by_body: np.ndarray  # (J,) bool
    coverage: float  # blanket over the silhouette / silhouette; NaN when unknown
    bbox: tuple[float, float, float, float]  # x, y, w, h px
    smpl_joints_cam: np.ndarray | None = None  # (24, 3) m, camera frame
    h36m_joints_cam: np.ndarray | None = None  # (17, 3) m, camera frame
    keypoints_px: np.ndarray | None = None  # (17, 2)


def read_json(path: Path) -> object:
    """A json file, or a FormatError naming it."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FormatError(f"{path}: no such file") from None
    except json.JSONDecodeError as err:
        raise FormatError(f"{path}: not valid json ({err.msg} at line {err.lineno})") from None


def read_coco_like(path: Path, what: str) -> dict:
    """A json with ``images`` and ``annotations`` (both our formats are COCO-shaped)."""
    data = read_json(path)
    if (
        not isinstance(data, dict)
        or not isinstance(data.get("images"), list)
        or not isinstance(data.get("annotations"), list)
    ):
        raise FormatError(f"{path}: not a {what} json (needs 'images' and 'annotations' lists)")
    return data


def each_annotation(images: list[dict], annotations: list[dict], path: Path) -> Iterator[tuple[int, int, dict, dict]]:
    """(n, k, image, annotation) per annotation: its position in the file and among its
    image's annotations; an annotation of an unlisted image is a FormatError."""
    by_id = {im["id"]: im for im in images}
    count: dict[int, int] = {}
    for n, a in enumerate(annotations):
        im = by_id.get(a.get("image_id"))
        if im is None:
            raise FormatError(
                f"{path}: annotation {a.get('id', n)} points at image {a.get('image_id')}, which is not listed"
            )
        k = count[im["id"]] = count.get(im["id"], -1) + 1
        yield n, k, im, a


def coverage_value(value: object) -> float:
    return float("nan") if value is None else float(value)  # type: ignore[arg-type]
