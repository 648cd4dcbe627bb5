"""The ground truth ``evaluate`` scores against, read through the formats' readers
(annotate.formats.read_people): our HybrIK json (3D, metres, camera frame) or our COCO
keypoints json (2D, pixels)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from blanketgen.annotate.formats import read_people
from blanketgen.annotate.people import FormatError
from blanketgen.body.joints import COCO17, H36M17, H36M17_SMPL, H36M_EVAL14, SMPL24


class EvaluationError(ValueError):
    """Bad ground truth or predictions; the message names the file and the entry."""


@dataclass
class GroundTruth:
    kind: str  # "3d" or "2d"
    joint_names: tuple[str, ...]
    ann_keys: list[tuple[int, int]]  # (image_id, k-th annotation of that image)
    person_ids: list[int]
    joints: np.ndarray  # (N, J, 3) metres (3D) or (N, J, 2) px (2D)
    visibility: np.ndarray  # (N, J) 0/1/2
    hidden_blanket: np.ndarray  # (N, J) bool
    hidden_body: np.ndarray  # (N, J) bool
    coverage: np.ndarray  # (N,) NaN when unknown
    sequence: list[str]
    scale: np.ndarray  # (N,) 2D normaliser (bbox max side), 1 for 3D
    file_names: list[str] = field(default_factory=list)
    ann_ids: list[int] = field(default_factory=list)
    by_image: dict[int, list[int]] = field(default_factory=dict)  # image id -> row indices


def load_ground_truth(path: Path, joints: str = "h36m14") -> GroundTruth:
    """``joints``: h36m14 (HybrIK's 14 Human3.6M evaluation joints, from h36m_joints) or
    smpl24 (SMPL's joints); both root-relative. Ignored for 2D (COCO's 17 keypoints)."""
    try:
        kind, people = read_people(path)
    except FormatError as err:
        raise EvaluationError(str(err)) from None
    rows: list[tuple[np.ndarray, list[int]]] = []
    for p in people:
        if kind == "2d":
            assert p.keypoints_px is not None
            rows.append((p.keypoints_px, list(range(17))))
        elif joints == "smpl24":
            assert p.smpl_joints_cam is not None
            rows.append((p.smpl_joints_cam - p.smpl_joints_cam[0], list(range(24))))
        else:
            assert p.h36m_joints_cam is not None
            h = p.h36m_joints_cam - p.h36m_joints_cam[0]
            rows.append((h[list(H36M_EVAL14)], [H36M17_SMPL[i] for i in H36M_EVAL14]))
    names = COCO17 if kind == "2d" else SMPL24 if joints == "smpl24" else tuple(H36M17[i] for i in H36M_EVAL14)
    count: dict[int, int] = {}
    keys = []
    for p in people:
        keys.append((p.image_id, count.get(p.image_id, 0)))
        count[p.image_id] = keys[-1][1] + 1
    gt = GroundTruth(
        kind,
        tuple(names),
        keys,
        [p.person_id for p in people],
        np.array([j for j, _ in rows]),
        np.array([p.visibility[sel] for p, (_, sel) in zip(people, rows, strict=True)]),
        np.array([p.hidden_by_blanket[sel] for p, (_, sel) in zip(people, rows, strict=True)]),
        np.array([p.hidden_by_body[sel] for p, (_, sel) in zip(people, rows, strict=True)]),
        np.array([p.coverage for p in people]),
        [p.sequence for p in people],
        np.array([max(p.bbox[2], p.bbox[3], 1.0) if kind == "2d" else 1.0 for p in people]),
        [p.file_name for p in people],
        [p.annotation_id for p in people],
    )
    for i, (image_id, _) in enumerate(gt.ann_keys):
        gt.by_image.setdefault(image_id, []).append(i)
    return gt
