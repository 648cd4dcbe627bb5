"""``blanketgen annotate export``: an annotation file as COCO keypoints json, one image per
frame and one person per image, v = 2 visible and v = 1 hidden by the blanket. It is the
layout of annotate.coco (so ``evaluate --gt`` reads it, and pycocotools), with each
keypoint's source and confidence as extras."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from blanketgen.annotate.coco import CATEGORY
from blanketgen.atomic import write_json_atomic
from blanketgen.body.joints import COCO17
from blanketgen.labelling.store import AnnotationStore

BOX_MARGIN = 0.1  # the person's box: the keypoints' extent grown by this share of its sides


def coco_document(store: AnnotationStore) -> dict:
    """The store's frames as a COCO keypoints document (images, annotations, categories)."""
    meta = store.meta
    w, h = int(meta["width"]), int(meta["height"])  # type: ignore[call-overload]
    names = meta.get("frame_names") or [f"{k:06d}" for k in range(store.frames)]
    sequence = str(meta.get("name") or Path(str(meta["recording"])).stem)
    p = store.points()
    images, annotations = [], []
    for f in range(store.frames):
        xy = p.xy[f]
        known = np.isfinite(xy).all(axis=1)
        inside = known & (xy[:, 0] >= 0) & (xy[:, 0] <= w) & (xy[:, 1] >= 0) & (xy[:, 1] <= h)
        v = np.where(inside, np.where(p.hidden[f], 1, 2), 0)
        images.append(
            {
                "id": f + 1,
                "file_name": str(names[f]),  # type: ignore[index]
                "width": w,
                "height": h,
                "source_sequence": sequence,
                "source_frame": f,
            }
        )
        flat = np.concatenate([np.where(v[:, None] > 0, np.round(np.nan_to_num(xy), 2), 0.0), v[:, None]], axis=1)
        annotations.append(
            {
                "id": f + 1,
                "image_id": f + 1,
                "category_id": 1,
                "iscrowd": 0,
                "keypoints": [float(x) if k % 3 < 2 else int(x) for k, x in enumerate(flat.reshape(-1))],
                "num_keypoints": int((v > 0).sum()),
                **_box(xy[inside], w, h),
                "hidden_by_blanket": [COCO17[k] for k in np.flatnonzero(v == 1)],
                "hidden_by_body": [],
                "person_id": 0,
                "keypoint_source": [str(s) for s in p.source[f]],
                "keypoint_confidence": [round(float(c), 4) for c in p.confidence[f]],
            }
        )
    return {
        "info": {"description": f"BlanketGen annotation of {meta['recording']}"},
        "images": images,
        "annotations": annotations,
        "categories": [CATEGORY],
    }


def _box(xy: np.ndarray, w: int, h: int) -> dict:
    """bbox [x, y, w, h] of the keypoints grown by BOX_MARGIN and clipped to the image, and
    its area (what OKS scales by)."""
    if not len(xy):
        return {"bbox": [0.0, 0.0, 0.0, 0.0], "area": 0.0}
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = BOX_MARGIN * (hi - lo)
    lo, hi = np.maximum(lo - pad, 0), np.minimum(hi + pad, [w, h])
    bw, bh = (float(d) for d in hi - lo)
    return {"bbox": [round(float(lo[0]), 2), round(float(lo[1]), 2), round(bw, 2), round(bh, 2)], "area": bw * bh}


def export_coco(ann: Path, out: Path) -> int:
    """Writes ``ann``'s keypoints to ``out`` (COCO json, atomically) -> frames written."""
    with AnnotationStore.open(ann) as store:
        doc = coco_document(store)
    write_json_atomic(out, doc)
    return len(doc["images"])
