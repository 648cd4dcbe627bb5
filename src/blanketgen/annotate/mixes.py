"""Training mixes for the webdataset export: originals interleaved with augmented samples,
and clips of consecutive frames.

An original is the blanket-free frame an augmented sample was made from, labelled with the
same keypoints, every joint the blanket alone hid made visible (v = 2); joints hidden by a
body or outside the image keep their label. A mix of ratio R holds every augmented sample
and round(R x N) of their originals (N augmented samples, R in [0, 1], halves rounded up),
which ones drawn by the seed, spread so that before each augmented sample (and at the end)
the originals so far are floor(M / N x the augmented ones so far), M = round(R x N).

A clip is T frames of one person in one generated video with consecutive source frames.
Each run of consecutive frames (a frame not written, or the person not annotated in it,
ends a run) is cut into clips from its first frame; the frames left at a run's end (fewer
than T) are dropped.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np
from pycocotools import mask as mask_utils

from blanketgen.annotate.hybrik import COVERAGE, HIDDEN_BY_BLANKET, HIDDEN_BY_BODY, VISIBILITY
from blanketgen.body.joints import COCO17

ORIGINAL, AUGMENTED = "original", "augmented"


def original_count(ratio: float, n: int) -> int:
    """Originals in a mix of ``n`` augmented samples at ``ratio`` (halves rounded up)."""
    return min(n, math.floor(ratio * n + 0.5))


def interleave(n: int, ratio: float, seed: int) -> list[tuple[int, str]]:
    """(unit index, kind) in stream order: every augmented unit in order, and the originals
    of ``original_count`` of them (drawn by ``seed``, kept in their twins' order) spread
    evenly between them."""
    m = original_count(ratio, n)
    chosen = sorted(int(i) for i in np.random.default_rng(seed).choice(n, size=m, replace=False)) if m else []
    order: list[tuple[int, str]] = []
    k = 0
    for i in range(n):
        order.append((i, AUGMENTED))
        while k < m and (k + 1) * n <= (i + 1) * m:
            order.append((chosen[k], ORIGINAL))
            k += 1
    return order


def clips(frames: Sequence[tuple[str, int, int]], length: int) -> list[list[int]]:
    """Clips of ``length`` as index lists into ``frames`` ((video, person, source frame) per
    annotated person): per video and person in order of first appearance, runs of
    consecutive source frames cut from their start, the remainder dropped."""
    tracks: dict[tuple[str, int], list[int]] = {}
    for i, (video, person, _frame) in enumerate(frames):
        tracks.setdefault((video, person), []).append(i)
    out: list[list[int]] = []
    for idx in tracks.values():
        idx = sorted(idx, key=lambda i: frames[i][2])
        run: list[int] = []
        for i in idx:
            if run and frames[i][2] != frames[run[-1]][2] + 1:
                run = []
            run.append(i)
            if len(run) == length:
                out.append(run)
                run = []
    return out


def _union_rle(a: object, b: object) -> tuple[dict, float] | None:
    """Two COCO RLEs (string counts) merged, and the union's area; None unless both are RLEs."""
    if not (isinstance(a, dict) and isinstance(b, dict) and "counts" in a and "counts" in b):
        return None
    rles = [
        {"size": r["size"], "counts": r["counts"].encode() if isinstance(r["counts"], str) else r["counts"]}
        for r in (a, b)
    ]
    merged = mask_utils.merge(rles, intersect=False)
    area = float(mask_utils.area(merged))
    merged["counts"] = merged["counts"].decode()
    return merged, area


def _empty_rle(like: dict) -> dict:
    h, w = like["size"]
    r = mask_utils.encode(np.zeros((h, w), dtype=np.uint8, order="F"))
    return {"size": [h, w], "counts": r["counts"].decode()}


def original_coco(annotation: dict) -> dict:
    """A COCO keypoints annotation as the original frame's label: keypoints hidden only by
    the blanket visible (v = 2), no blanket (empty blanket mask, coverage 0), the person's
    mask the union of its visible part and the part the blanket covered."""
    a = copy.deepcopy(annotation)
    body = set(a.get("hidden_by_body", []))
    kp = list(a.get("keypoints", []))
    for name in set(a.get("hidden_by_blanket", [])) - body:
        j = COCO17.index(name)
        if kp[3 * j + 2] > 0:
            kp[3 * j + 2] = 2
    a["keypoints"] = kp
    a["hidden_by_blanket"] = []
    if "blanket_coverage" in a:
        a["blanket_coverage"] = 0.0
    merged = _union_rle(a.get("segmentation"), a.get("blanket_segmentation"))
    if merged is not None:
        a["segmentation"], a["area"] = merged
        a["blanket_segmentation"] = _empty_rle(merged[0])
    return a


def original_hybrik(image: dict, annotation: dict) -> tuple[dict, dict]:
    """A HybrIK image and annotation as the original frame's: SMPL joints hidden only by the
    blanket visible (v = 2), none hidden by the blanket, coverage 0."""
    im, a = copy.deepcopy(image), copy.deepcopy(annotation)
    if COVERAGE in im:
        im[COVERAGE] = 0.0
    if COVERAGE in a:
        a[COVERAGE] = 0.0
    vis, blanket, body = a.get(VISIBILITY), a.get(HIDDEN_BY_BLANKET), a.get(HIDDEN_BY_BODY)
    if vis is not None and blanket is not None:
        body = body if body is not None else [0] * len(vis)
        a[VISIBILITY] = [2 if (bl and not bo and v > 0) else v for v, bl, bo in zip(vis, blanket, body, strict=True)]
        a[HIDDEN_BY_BLANKET] = [0] * len(blanket)
    return im, a
