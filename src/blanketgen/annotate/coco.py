"""COCO keypoints json for 2D HPE trainers (mmpose, ViTPose), with the blanket labelled.

Per image: id (the same as in the split's HybrIK json), file_name relative to
``DIR/imageFiles`` (``<split>/<sequence>/<video>/image_XXXXX.jpg``), width, height, and
the source sequence and frame. Per annotation: the 17 COCO keypoints ``[x, y, v]`` with
v = 2 visible, 1 hidden by the blanket or a body, 0 outside the image (then x = y = 0, as
COCO writes unlabelled points); ``num_keypoints`` (v > 0); ``bbox`` [x, y, w, h] of the
whole projected body, clipped to the image; ``area`` the pixels of the subject's
silhouette as seen without the blanket (what OKS scales by, so a covered person is not
judged as a tiny one); ``segmentation`` the visible part of the person and
``blanket_segmentation`` the blanket over the person's silhouette, both COCO RLE.
Extras: ``blanket_coverage`` (blanket_segmentation / silhouette), ``hidden_by_blanket`` and
``hidden_by_body`` (keypoint names), ``person_id``, ``video``, ``source_frame``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pycocotools import mask as mask_utils

from blanketgen.annotate.people import FormatError, LabelledPerson, coverage_value, each_annotation, read_coco_like
from blanketgen.atomic import write_json_atomic
from blanketgen.body.joints import COCO17, COCO_BODY_FROM_SMPL, COCO_SKELETON

CATEGORY = {"id": 1, "name": "person", "supercategory": "person", "keypoints": list(COCO17), "skeleton": COCO_SKELETON}


def rle(mask: np.ndarray) -> dict:
    """(H, W) bool -> COCO compressed RLE with a str ``counts`` (json-safe)."""
    r = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    return {"size": [int(r["size"][0]), int(r["size"][1])], "counts": r["counts"].decode("ascii")}


def decode(r: dict) -> np.ndarray:
    """COCO RLE (str or bytes counts) -> (H, W) bool."""
    counts = r["counts"].encode("ascii") if isinstance(r["counts"], str) else r["counts"]
    return mask_utils.decode({"size": r["size"], "counts": counts}).astype(bool)


def coco_view(labels, smpl_px: np.ndarray, face_px: np.ndarray) -> tuple[np.ndarray, ...]:
    """annotate.labels.SubjectLabels over 24 SMPL joints + 5 face landmarks -> COCO's 17
    (keypoints px (17, 2), v, hidden_by_blanket, hidden_by_body)."""
    idx = np.r_[24:29, list(COCO_BODY_FROM_SMPL)]
    kp = np.concatenate([np.asarray(face_px)[:5], np.asarray(smpl_px)[list(COCO_BODY_FROM_SMPL)]])
    return kp, labels.v[idx], labels.hidden_by_blanket[idx], labels.hidden_by_body[idx]


def person_annotation(
    keypoints_px: np.ndarray,
    v: np.ndarray,
    bbox: list[float],
    area: float,
    visible_mask: np.ndarray,
    blanket_mask: np.ndarray,
    hidden_by_blanket: np.ndarray,
    hidden_by_body: np.ndarray,
    coverage: float,
    **extra: object,
) -> dict:
    """One person's COCO annotation without its ids (see the module doc for the fields)."""
    kp = np.asarray(keypoints_px, dtype=np.float64).reshape(17, 2)
    v = np.asarray(v, dtype=int).reshape(17)
    flat = np.concatenate([np.where(v[:, None] > 0, np.round(kp, 2), 0.0), v[:, None]], axis=1)
    return {
        "category_id": 1,
        "iscrowd": 0,
        "keypoints": [float(x) if k % 3 < 2 else int(x) for k, x in enumerate(flat.reshape(-1))],
        "num_keypoints": int((v > 0).sum()),
        "bbox": [round(float(b), 2) for b in bbox],
        "area": float(area),
        "segmentation": rle(visible_mask),
        "blanket_segmentation": rle(blanket_mask),
        "blanket_coverage": None if not np.isfinite(coverage) else round(float(coverage), 4),
        "hidden_by_blanket": [COCO17[k] for k in np.where(np.asarray(hidden_by_blanket) & (v > 0))[0]],
        "hidden_by_body": [COCO17[k] for k in np.where(np.asarray(hidden_by_body) & (v > 0))[0]],
        **extra,
    }


def coco_person(labels, smpl_px: np.ndarray, face_px: np.ndarray, bbox: list[float], **extra: object) -> dict:
    """annotate.labels.SubjectLabels (24 SMPL joints + 5 face landmarks) -> COCO annotation."""
    kp, v, blanket, body = coco_view(labels, smpl_px, face_px)
    return person_annotation(
        kp,
        v,
        bbox,
        float(labels.silhouette_px),
        labels.visible_mask,
        labels.blanket_over_mask,
        blanket,
        body,
        labels.coverage,
        **extra,
    )


@dataclass
class CocoKeypointsJson:
    """One split's images and person annotations."""

    images: list[dict] = field(default_factory=list)
    annotations: list[dict] = field(default_factory=list)

    def add_image(self, image_id: int, file_name: str, width: int, height: int, **extra: object) -> None:
        self.images.append(
            {"id": int(image_id), "file_name": file_name, "width": int(width), "height": int(height), **extra}
        )

    def add_annotation(self, image_id: int, ann: dict) -> dict:
        ann = {"id": len(self.annotations) + 1, "image_id": int(image_id), **ann}  # COCOeval reads id 0 as "unmatched"
        self.annotations.append(ann)
        return ann


INFO = {"description": "BlanketGen: blanket-occluded frames, keypoint visibility from the simulated blanket"}


def write(path: Path, doc: CocoKeypointsJson) -> None:
    write_json_atomic(
        path, {"info": INFO, "images": doc.images, "annotations": doc.annotations, "categories": [CATEGORY]}
    )


def read(path: Path) -> CocoKeypointsJson:
    data = read_coco_like(path, "COCO keypoints")
    return CocoKeypointsJson(data["images"], data["annotations"])


def people(doc: CocoKeypointsJson, path: Path) -> list[LabelledPerson]:
    """Every person annotation with its 17 keypoints and labels."""
    names = np.array(COCO17)
    out: list[LabelledPerson] = []
    for n, k, im, a in each_annotation(doc.images, doc.annotations, path):
        try:
            kp = np.asarray(a["keypoints"], dtype=np.float64).reshape(17, 3)
            x, y, w, h = (float(b) for b in a["bbox"])
            out.append(
                LabelledPerson(
                    image_id=im["id"],
                    annotation_id=a.get("id", n),
                    person_id=int(a.get("person_id", k)),
                    sequence=im.get("source_sequence") or im.get("sequence", "?"),
                    file_name=im["file_name"],
                    label_joints=COCO17,
                    visibility=kp[:, 2].astype(int),
                    hidden_by_blanket=np.isin(names, a.get("hidden_by_blanket", [])),
                    hidden_by_body=np.isin(names, a.get("hidden_by_body", [])),
                    coverage=coverage_value(a.get("blanket_coverage", im.get("blanket_coverage"))),
                    bbox=(x, y, w, h),
                    keypoints_px=kp[:, :2],
                )
            )
        except (KeyError, ValueError, TypeError) as err:
            raise FormatError(f"{path}: annotation {a.get('id', n)} lacks or mangles a field ({err})") from None
    return out
