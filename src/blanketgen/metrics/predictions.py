"""Predictions of an HPE model, read in the layouts models write, and matched to the
ground-truth people of our jsons.

Predictions, matched to ground-truth annotations:

3D, metres unless ``pred_units="mm"``:
- json list of ``{"image_id": int, "joints": [[x, y, z], ...]}``, optionally with
  ``"person_id"`` (default: the image's annotations in order) or ``"annotation_id"``;
- json dict keyed by image id: ``{"12": [[x, y, z], ...]}`` or ``{"12": {"joints": ...}}``;
  HybrIK's in-memory ``kpt_preds`` layout ``{"12": {"xyz_17": ..., "xyz_24": ...}}`` is
  read too (``xyz_*`` are in units of HybrIK's 2.2 m box, as HybrIK scales them);
- HybrIK's saved result file: a list of ``{"img_name", "joint_cam", "bbox", "root_cam"}``
  (root-relative metres), matched by ``img_name`` ending in ``<sequence>/<file_name>``;
- npz with arrays ``image_id`` (N,) and ``joints`` (N, J, 3) (``person_id`` optional), or
  one array per image id (``"12"``: (J, 3)).
Joints may be 24 (SMPL), 17 (Human3.6M) or 14 (HybrIK's H36M evaluation joints, taken
as root-relative already). Both are root-aligned at the pelvis before MPJPE.

2D: COCO results (``[{"image_id", "keypoints": [x, y, s] * 17, ...}]``), matched within an
image by ``person_id`` when given, otherwise by the assignment of least keypoint distance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from blanketgen.annotate.people import FormatError, read_json
from blanketgen.metrics.ground_truth import EvaluationError, GroundTruth

HYBRIK_BOX_M = 2.2  # HybrIK's bbox_3d_shape: its xyz_* outputs are in this unit


def _read_json(path: Path) -> object:
    try:
        return read_json(path)
    except FormatError as err:
        raise EvaluationError(str(err)) from None


def _as_joints(value, where: str) -> np.ndarray:
    if isinstance(value, dict):
        for key in ("joints", "xyz_17", "xyz_24", "joint_cam", "keypoints"):
            if key in value:
                scale = HYBRIK_BOX_M if key.startswith("xyz_") else 1.0
                return _as_joints(value[key], where) * scale
        raise EvaluationError(f"{where}: no 'joints' (or HybrIK's xyz_17 / xyz_24 / joint_cam) in the entry")
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise EvaluationError(f"{where}: joints are not a numeric array") from None
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise EvaluationError(f"{where}: joints have shape {a.shape}, expected (J, 3) or (J, 2)")
    if not np.isfinite(a).all():
        raise EvaluationError(f"{where}: joints contain NaN or infinity")
    return a


def load_predictions(path: Path, gt: GroundTruth, pred_units: str = "m") -> dict[int, np.ndarray]:
    """Row index of the ground truth -> predicted joints (J, 3) metres / (17, 2) px."""
    path = Path(path)
    entries: list[
        tuple[int | None, int | None, int | None, np.ndarray, str | None]
    ] = []  # image, person, ann, joints, img_name
    if path.suffix == ".npz":
        try:
            npz = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as err:
            raise EvaluationError(f"{path}: not a readable npz ({err})") from None
        if "joints" in npz.files:
            if "image_id" not in npz.files:
                raise EvaluationError(f"{path}: has 'joints' but no 'image_id' array")
            ids, js = npz["image_id"], npz["joints"]
            pids = npz["person_id"] if "person_id" in npz.files else [None] * len(ids)
            if len(ids) != len(js):
                raise EvaluationError(f"{path}: {len(ids)} image ids but {len(js)} joint sets")
            if len(pids) != len(ids):
                raise EvaluationError(f"{path}: {len(ids)} image ids but {len(pids)} person ids")
            entries = [
                (int(i), None if p is None else int(p), None, _as_joints(j, f"{path}[{k}]"), None)
                for k, (i, p, j) in enumerate(zip(ids, pids, js, strict=True))
            ]
        else:
            entries = [(int(k), None, None, _as_joints(npz[k], f"{path}[{k}]"), None) for k in npz.files]
    else:
        data = _read_json(path)
        if isinstance(data, dict):
            for k, val in data.items():
                try:
                    image_id = int(k)
                except ValueError:
                    raise EvaluationError(f"{path}: key '{k}' is not an image id") from None
                entries.append((image_id, None, None, _as_joints(val, f"{path}['{k}']"), None))
        elif isinstance(data, list):
            for k, e in enumerate(data):
                where = f"{path}[{k}]"
                if not isinstance(e, dict):
                    raise EvaluationError(f"{where}: expected an object with image_id and joints")
                if "img_name" in e and "image_id" not in e:
                    entries.append((None, None, None, _as_joints(e["joint_cam"], where), str(e["img_name"])))
                    continue
                if "image_id" not in e and "annotation_id" not in e:
                    raise EvaluationError(f"{where}: no image_id")
                joints = e.get("keypoints", e)
                j = _as_joints(
                    np.asarray(joints, dtype=np.float64).reshape(-1, 3)[:, :2] if "keypoints" in e else joints, where
                )
                entries.append((e.get("image_id"), e.get("person_id"), e.get("annotation_id"), j, None))
        else:
            raise EvaluationError(f"{path}: expected a json list or object of predictions")
    if not entries:
        raise EvaluationError(f"{path}: no predictions")
    scale = 0.001 if pred_units == "mm" else 1.0
    if gt.kind == "3d":
        entries = [(i, p, a, j * scale, n) for i, p, a, j, n in entries]
    return _match(entries, gt, path)


def _match(entries, gt: GroundTruth, path: Path) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    by_name: dict[str, list[int]] = {}
    for i, f in enumerate(gt.file_names):
        by_name.setdefault(f, []).append(i)
    seen_in_image: dict[object, int] = {}
    pending_2d: dict[int, list[np.ndarray]] = {}
    for image_id, person, ann_id, joints, img_name in entries:
        if img_name is not None:  # HybrIK's result file: by path, then order within the image
            suffix = [f for f in by_name if img_name.replace("\\", "/").endswith(f)]
            if not suffix:
                raise EvaluationError(f"{path}: prediction for {img_name} matches no image of the ground truth")
            rows = by_name[max(suffix, key=len)]
            key: tuple[object, ...] = ("name", rows[0])
        elif ann_id is not None:
            rows = [r for r, i in enumerate(gt.ann_ids) if i == int(ann_id)]
            if not rows:
                raise EvaluationError(
                    f"{path}: prediction for annotation {ann_id}, which the ground truth does not have"
                )
            key = ("ann", ann_id)
        else:
            rows = gt.by_image.get(int(image_id), [])
            if not rows:
                raise EvaluationError(f"{path}: prediction for image {image_id}, which the ground truth does not have")
            if person is not None:
                rows = [r for r in rows if gt.person_ids[r] == int(person)]
                if not rows:
                    raise EvaluationError(
                        f"{path}: prediction for image {image_id} person {person}, not in the ground truth"
                    )
            elif gt.kind == "2d" and len(rows) > 1:
                pending_2d.setdefault(int(image_id), []).append(joints)
                continue
            key = ("img", image_id, person)
        k = seen_in_image.get(key, 0)
        seen_in_image[key] = k + 1
        if k >= len(rows):
            raise EvaluationError(f"{path}: more predictions than ground-truth people for {key[1]}")
        out[rows[k]] = joints
    for image_id, preds in pending_2d.items():  # several people, no ids: least keypoint distance
        rows = gt.by_image[image_id]
        cost = np.array([[np.nanmean(np.linalg.norm(p[:, :2] - gt.joints[r], axis=1)) for r in rows] for p in preds])
        for pi, ri in zip(*linear_sum_assignment(cost), strict=True):
            out[rows[ri]] = preds[pi]
    return out
