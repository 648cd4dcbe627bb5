"""SLP's scores of a 2D pose model: PCKh@0.5, PCK@0.05 and PCK@0.1 of the box, NME, per
cover condition and per joint (docs/datasets/slp.md states every rule).

- head size: |head top - thorax| of the label, per frame; PCKh counts a distance equal to
  half of it as correct, as SLP's own ``utils.pck`` does;
- box: the label's 14 joints' bounding box, its side max(w, h); PCK@t is a distance below
  t x side, NME the mean distance over the side;
- a frame with no prediction is a person the model did not find: wrong at every threshold,
  left out of NME, counted as missed (as ``evaluate`` treats detector misses).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from blanketgen.annotate.people import FormatError, read_json
from blanketgen.datasets.slp import CONDITIONS, HEAD_TOP, LSP14, THORAX, Sample, SLPError
from blanketgen.metrics import nme, pck_2d

# COCO-17 index of each of LSP-14's first 12 joints (ankles, knees, hips, wrists, elbows, shoulders).
COCO_OF_LSP = (16, 14, 12, 11, 13, 15, 10, 8, 6, 5, 7, 9)
COCO_NOSE, COCO_SHOULDERS = 0, (5, 6)
HEAD_TOP_FRACTION = 0.75  # head top = nose + this x (nose - thorax)
THRESHOLDS = {"pck@0.05": 0.05, "pck@0.1": 0.1}
PCKH = 0.5


def coco_to_lsp(kp: np.ndarray) -> np.ndarray:
    """COCO-17 keypoints (17, >=2) -> LSP-14 (14, 2): twelve joints taken as they are, the
    thorax the shoulders' midpoint, the head top the nose moved away from the thorax by
    ``HEAD_TOP_FRACTION`` of their distance."""
    kp = np.asarray(kp, dtype=np.float64)[:, :2]
    thorax = kp[list(COCO_SHOULDERS)].mean(0)
    head_top = kp[COCO_NOSE] + HEAD_TOP_FRACTION * (kp[COCO_NOSE] - thorax)
    return np.concatenate([kp[list(COCO_OF_LSP)], thorax[None], head_top[None]])


def joints_box(joints: np.ndarray) -> tuple[float, float, float, float]:
    """The (x, y, w, h) bounding box of one frame's (14, 2) joints."""
    lo, hi = joints.min(0), joints.max(0)
    return float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])


def _scores(P: np.ndarray, G: np.ndarray, per_joint: bool) -> dict:
    found = ~np.isnan(P).any(axis=(1, 2))
    head = np.linalg.norm(G[:, HEAD_TOP] - G[:, THORAX], axis=-1)
    side = np.ptp(G, axis=1).max(axis=1)
    out = {"pckh@0.5": pck_2d(P, G, PCKH, head, per_joint=per_joint, inclusive=True)}
    out.update({k: pck_2d(P, G, t, side, per_joint=per_joint) for k, t in THRESHOLDS.items()})
    seen = np.repeat(found[:, None], G.shape[1], axis=1)
    out["nme"] = nme(np.where(seen[..., None], P, G), G, side, seen, per_joint) if found.any() else None
    return out


def _group(P: np.ndarray, G: np.ndarray) -> dict:
    res = {"images": len(G), "missed": int(np.isnan(P).any(axis=(1, 2)).sum()), **_scores(P, G, False)}
    joint = _scores(P, G, True)
    res["per_joint"] = {
        name: {k: (None if v is None else float(v[j])) for k, v in joint.items()} for j, name in enumerate(LSP14)
    }
    return res


def score(samples: list[Sample], preds: dict[str, np.ndarray]) -> dict:
    """Samples and the LSP-14 (14, 2) prediction of each found one, by ``Sample.key`` -> the
    table: per condition present, then all of them together."""
    nan = np.full((14, 2), np.nan)
    conds = [c for c in CONDITIONS if any(s.condition == c for s in samples)]
    result: dict = {"subjects": sorted({s.subject for s in samples}), "conditions": {}}
    everything = []
    for c in conds:
        rows = [s for s in samples if s.condition == c]
        G = np.stack([s.joints for s in rows])
        P = np.stack([preds.get(s.key, nan) for s in rows])
        result["conditions"][c] = _group(P, G)
        everything.append((P, G))
    result["all"] = _group(np.concatenate([p for p, _ in everything]), np.concatenate([g for _, g in everything]))
    return result


def read_predictions(path: Path, samples: list[Sample]) -> dict[str, np.ndarray]:
    """A COCO-results-shaped json list: ``image_id`` the image path relative to the SLP root
    (``danaLab/00091/RGB/cover1/image_000001.png``), ``keypoints`` [x, y, score] x 17 (COCO-17,
    mapped by ``coco_to_lsp``) or x 14 (LSP-14), 0-based pixels. Of several entries for one
    image the highest ``score`` counts; entries for images not evaluated are ignored."""
    try:
        data = read_json(path)
    except FormatError as err:
        raise SLPError(str(err)) from None
    if not isinstance(data, list):
        raise SLPError(f"{path}: expected a json list of {{image_id, keypoints}} entries")
    wanted = {s.key for s in samples}
    best: dict[str, tuple[float, np.ndarray]] = {}
    for n, e in enumerate(data):
        if not isinstance(e, dict) or not isinstance(e.get("image_id"), str) or "keypoints" not in e:
            raise SLPError(f"{path}: entry {n} needs image_id (the image's path relative to the root) and keypoints")
        try:
            kp = np.asarray(e["keypoints"], dtype=np.float64).reshape(-1, 3)
        except (TypeError, ValueError):
            raise SLPError(
                f"{path}: entry {n} ({e['image_id']}): keypoints must be numbers, [x, y, score] x 17 or 14"
            ) from None
        if len(kp) not in (17, 14) or not np.isfinite(kp).all():
            raise SLPError(f"{path}: entry {n} ({e['image_id']}): keypoints must be 17 x 3 or 14 x 3 finite numbers")
        key = e["image_id"].replace("\\", "/").removeprefix("./")
        if key not in wanted:
            continue
        s = float(e.get("score", kp[:, 2].mean()))
        if key not in best or s > best[key][0]:
            best[key] = (s, coco_to_lsp(kp) if len(kp) == 17 else kp[:, :2])
    if samples and not best:
        raise SLPError(f"{path}: no entry matches an evaluated image (image_id like {samples[0].key!r})")
    return {k: v for k, (_, v) in best.items()}
