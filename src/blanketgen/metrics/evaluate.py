"""`blanketgen evaluate`: an HPE model's predictions against our ground truth, broken down
by what the blanket does (Table 6.1, and where the error comes from).

Ground truth: our HybrIK json (3D) or COCO keypoints json (2D), read by
metrics.ground_truth; predictions in the layouts of metrics.predictions.

Breakdowns: all joints; joints visible (v = 2) vs hidden by the blanket vs hidden by a
body; blanket coverage of the person's silhouette in bins; per sequence. Errors in mm (3D)
or as a fraction of the bbox size max(w, h) (2D).

A 2D prediction of NaN keypoints is a person the model did not find (``baseline``: a
detector miss): wrong at every PCK threshold, left out of NME (which has no value for it),
and counted as ``missed``.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from blanketgen.body.joints import H36M_EVAL14
from blanketgen.metrics import auc, mpjpe, nme, pa_mpjpe, pck, pck_2d
from blanketgen.metrics.ground_truth import EvaluationError, GroundTruth

PCK_MM = 150.0
AUC_MM = np.arange(0.0, 151.0, 5.0)
PCK2D = (0.05, 0.1)
COVERAGE_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0001)


def _summary(P: np.ndarray, G: np.ndarray, mask: np.ndarray, kind: str, scale: np.ndarray | None) -> dict:
    """The measures of blanketgen.metrics over the (frame, joint) pairs in mask; the
    alignments (Procrustes) still use every joint of a frame."""
    n = int(mask.sum())
    if n == 0:
        return {"joints": 0}
    if scale is not None:  # 2D; NaN predictions (nobody found) fail every PCK threshold
        found = mask & np.isfinite(P).all(-1)
        pcks = {f"pck@{t}": pck_2d(P, G, t, scale, mask) for t in PCK2D}
        return {
            "joints": n,
            **pcks,
            "nme": nme(np.where(found[..., None], P, G), G, scale, found) if found.any() else None,
            "missed": int(n - found.sum()),
        }
    return {
        "joints": n,
        "mpjpe_mm": mpjpe(P, G, visible=mask),
        "pa_mpjpe_mm": pa_mpjpe(P, G, visible=mask),
        f"pck@{PCK_MM:.0f}mm": pck(P, G, PCK_MM, visible=mask),
        "auc": auc(P, G, AUC_MM, visible=mask),
    }


def evaluate(gt: GroundTruth, preds: dict[int, np.ndarray], allow_missing: bool = False) -> dict:
    missing = [r for r in range(len(gt.ann_keys)) if r not in preds]
    if missing and not allow_missing:
        i, _k = gt.ann_keys[missing[0]]
        raise EvaluationError(
            f"{len(missing)} of {len(gt.ann_keys)} ground-truth people have no prediction "
            f"(first: image {i}, person {gt.person_ids[missing[0]]}); pass --allow-missing to skip them"
        )
    rows = np.array(sorted(preds))
    J = len(gt.joint_names)
    picked = []
    for r in rows:
        p = preds[r]
        if gt.kind == "3d":
            p = _select_3d(p, J, r)
        elif p.shape[0] != 17:
            raise EvaluationError(f"prediction for image {gt.ann_keys[r][0]} has {p.shape[0]} keypoints, COCO has 17")
        picked.append(p[:, : gt.joints.shape[2]])
    P = np.array(picked)
    G = gt.joints[rows]
    vis, hb, hd = gt.visibility[rows], gt.hidden_blanket[rows], gt.hidden_body[rows]
    if gt.kind == "3d":
        P, G, scale = P * 1000.0, G * 1000.0, None  # metres in, mm out
        labelled = np.ones(vis.shape, dtype=bool)
    else:
        scale = gt.scale[rows]
        labelled = vis > 0  # v = 0: outside the image, no label

    def summary(mask: np.ndarray) -> dict:
        return _summary(P, G, labelled & mask, gt.kind, scale)

    def people(m: np.ndarray) -> dict:
        return {**summary(np.broadcast_to(m[:, None], vis.shape)), "people": int(m.sum())}

    column = np.arange(J)[None, :]
    result: dict[str, Any] = {
        "kind": gt.kind,
        "joints": list(gt.joint_names),
        "people": len(rows),
        "missing": len(missing),
        "all": summary(labelled),
        "visibility": {
            "visible": summary(vis == 2),
            "hidden_by_blanket": summary(hb),
            "hidden_by_body": summary(hd & ~hb),
            "outside_image": summary(vis == 0),
        },
        "coverage": {},
        "sequence": {},
        "per_joint": {n: summary(np.broadcast_to(column == j, vis.shape)) for j, n in enumerate(gt.joint_names)},
    }
    cov = gt.coverage[rows]
    for lo, hi in itertools.pairwise(COVERAGE_BINS):
        result["coverage"][f"{lo:.1f}-{min(hi, 1.0):.1f}"] = people((cov >= lo) & (cov < hi))
    if np.isnan(cov).any():
        result["coverage"]["unknown"] = people(np.isnan(cov))
    seqs = np.array([gt.sequence[r] for r in rows])
    for name in sorted(set(seqs)):
        result["sequence"][name] = people(seqs == name)
    if gt.kind == "3d":
        result["pck_curve_mm"] = {
            "thresholds": AUC_MM.tolist(),
            "pck": [pck(P, G, t, visible=labelled) for t in AUC_MM],
        }
    else:
        ts = np.linspace(0, 0.2, 21)
        result["pck_curve_bbox"] = {"thresholds": ts.tolist(), "pck": [pck_2d(P, G, t, scale, labelled) for t in ts]}
    return result


def _select_3d(p: np.ndarray, J: int, r: int) -> np.ndarray:
    if p.shape[1] != 3:
        raise EvaluationError(f"prediction row {r}: 3D ground truth needs (J, 3) joints, got {p.shape}")
    n = p.shape[0]
    if J == 14:
        if n == 17:
            return (p - p[0])[list(H36M_EVAL14)]
        if n == 14:
            return p  # HybrIK's 14 evaluation joints, root-relative already
    elif J == 24 and n in (24, 29):
        return (p - p[0])[:24]
    raise EvaluationError(
        f"prediction row {r}: {n} joints, but --joints {'h36m14' if J == 14 else 'smpl24'} "
        f"needs {'17 (Human3.6M) or 14' if J == 14 else '24 (SMPL)'}"
    )
