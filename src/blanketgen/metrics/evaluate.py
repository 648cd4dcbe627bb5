"""`blanketgen evaluate`: an HPE model's predictions against our ground truth, broken down
by what the blanket does (Table 6.1, and where the error comes from).

Ground truth: our HybrIK json (3D: ``smpl_joint_cam`` or ``h36m_joints``, metres) or our
COCO keypoints json (2D, pixels). Predictions, matched to ground-truth annotations:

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

Breakdowns: all joints; joints visible (v = 2) vs hidden by the blanket vs hidden by a
body; blanket coverage of the person's silhouette in bins; per sequence. Errors in mm (3D)
or as a fraction of the bbox size max(w, h) (2D).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from blanketgen.body.joints import COCO17, H36M17, H36M17_SMPL, H36M_EVAL14, SMPL24
from blanketgen.metrics import auc, mpjpe, nme, pa_mpjpe, pck, pck_2d

HYBRIK_BOX_M = 2.2  # HybrIK's bbox_3d_shape: its xyz_* outputs are in this unit
PCK_MM = 150.0
AUC_MM = np.arange(0.0, 151.0, 5.0)
PCK2D = 0.05
COVERAGE_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0001)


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


def _read_json(path: Path) -> object:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise EvaluationError(f"{path}: no such file") from None
    except json.JSONDecodeError as err:
        raise EvaluationError(f"{path}: not valid json ({err.msg} at line {err.lineno})") from None


def load_ground_truth(path: Path, joints: str = "h36m14") -> GroundTruth:
    data = _read_json(path)
    if not isinstance(data, dict) or "images" not in data or "annotations" not in data:
        raise EvaluationError(f"{path}: not a BlanketGen annotation json (needs 'images' and 'annotations')")
    images = {im["id"]: im for im in data["images"]}
    anns = data["annotations"]
    if not anns:
        raise EvaluationError(f"{path}: no annotations to evaluate against")
    is_2d = "keypoints" in anns[0] and "smpl_joint_cam" not in anns[0]
    rows: dict[str, list] = {k: [] for k in ("key", "pid", "j", "v", "hb", "hd", "cov", "seq", "scale", "file", "id")}
    count: dict[int, int] = {}
    for n, a in enumerate(anns):
        im = images.get(a["image_id"])
        if im is None:
            raise EvaluationError(f"{path}: annotation {a.get('id', n)} points at image {a['image_id']}, which is not listed")
        k = count.get(a["image_id"], 0)
        count[a["image_id"]] = k + 1
        try:
            if is_2d:
                kp = np.asarray(a["keypoints"], dtype=np.float64).reshape(17, 3)
                j, v = kp[:, :2], kp[:, 2].astype(int)
                hb = np.isin(np.array(COCO17), a.get("hidden_by_blanket", []))
                hd = np.isin(np.array(COCO17), a.get("hidden_by_body", []))
                scale = max(a["bbox"][2], a["bbox"][3], 1.0)
            else:
                v24 = np.asarray(a.get("smpl_joint_visibility", [2] * 24), dtype=int)
                hb24 = np.asarray(a.get("smpl_joint_hidden_by_blanket", [0] * 24), dtype=bool)
                hd24 = np.asarray(a.get("smpl_joint_hidden_by_body", [0] * 24), dtype=bool)
                if joints == "smpl24":
                    j, sel = np.asarray(a["smpl_joint_cam"], dtype=np.float64).reshape(24, 3), list(range(24))
                    j = j - j[0]
                else:
                    h = np.asarray(a["h36m_joints"], dtype=np.float64).reshape(17, 3)
                    h = h - h[0]
                    sel = [H36M17_SMPL[i] for i in H36M_EVAL14]
                    j = h[list(H36M_EVAL14)]
                v, hb, hd = v24[sel], hb24[sel], hd24[sel]
                scale = 1.0
        except (KeyError, ValueError, TypeError) as err:
            raise EvaluationError(f"{path}: annotation {a.get('id', n)} lacks or mangles a field ({err})") from None
        cov = a.get("blanket_coverage", im.get("blanket_coverage"))
        for key, val in (("key", (a["image_id"], k)), ("pid", int(a.get("person_id", k))), ("j", j), ("v", v), ("hb", hb),
                         ("hd", hd), ("cov", np.nan if cov is None else float(cov)),
                         ("seq", im.get("source_sequence") or im.get("sequence", "?")), ("scale", scale),
                         ("file", f"{im.get('sequence', '')}/{im['file_name']}".lstrip("/")), ("id", a.get("id", n))):
            rows[key].append(val)
    names = COCO17 if is_2d else SMPL24 if joints == "smpl24" else tuple(H36M17[i] for i in H36M_EVAL14)
    gt = GroundTruth("2d" if is_2d else "3d", tuple(names), rows["key"], rows["pid"], np.array(rows["j"]), np.array(rows["v"]),
                     np.array(rows["hb"]), np.array(rows["hd"]), np.array(rows["cov"]), rows["seq"], np.array(rows["scale"]),
                     rows["file"], rows["id"])
    for i, (image_id, _) in enumerate(gt.ann_keys):
        gt.by_image.setdefault(image_id, []).append(i)
    return gt


# -- predictions ---------------------------------------------------------------------------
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
    entries: list[tuple[int | None, int | None, int | None, np.ndarray, str | None]] = []  # image, person, ann, joints, img_name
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
            entries = [(int(i), None if p is None else int(p), None, _as_joints(j, f"{path}[{k}]"), None)
                       for k, (i, p, j) in enumerate(zip(ids, pids, js))]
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
                joints = e["keypoints"] if "keypoints" in e else e
                j = _as_joints(np.asarray(joints, dtype=np.float64).reshape(-1, 3)[:, :2] if "keypoints" in e else joints, where)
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
            key = ("name", rows[0])
        elif ann_id is not None:
            rows = [r for r, i in enumerate(gt.ann_ids) if i == int(ann_id)]
            if not rows:
                raise EvaluationError(f"{path}: prediction for annotation {ann_id}, which the ground truth does not have")
            key = ("ann", ann_id)
        else:
            rows = gt.by_image.get(int(image_id), [])
            if not rows:
                raise EvaluationError(f"{path}: prediction for image {image_id}, which the ground truth does not have")
            if person is not None:
                rows = [r for r in rows if gt.person_ids[r] == int(person)]
                if not rows:
                    raise EvaluationError(f"{path}: prediction for image {image_id} person {person}, not in the ground truth")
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
        for pi, ri in zip(*linear_sum_assignment(cost)):
            out[rows[ri]] = preds[pi]
    return out


# -- evaluation ----------------------------------------------------------------------------
def _summary(P: np.ndarray, G: np.ndarray, mask: np.ndarray, kind: str, scale: np.ndarray | None) -> dict:
    """The measures of blanketgen.metrics over the (frame, joint) pairs in mask; the
    alignments (Procrustes) still use every joint of a frame."""
    n = int(mask.sum())
    if n == 0:
        return {"joints": 0}
    if kind == "2d":
        return {"joints": n, f"pck@{PCK2D}": pck_2d(P, G, PCK2D, scale, mask), "nme": nme(P, G, scale, mask)}
    return {"joints": n, "mpjpe_mm": mpjpe(P, G, visible=mask), "pa_mpjpe_mm": pa_mpjpe(P, G, visible=mask),
            f"pck@{PCK_MM:.0f}mm": pck(P, G, PCK_MM, visible=mask), "auc": auc(P, G, AUC_MM, visible=mask)}


def evaluate(gt: GroundTruth, preds: dict[int, np.ndarray], allow_missing: bool = False) -> dict:
    missing = [r for r in range(len(gt.ann_keys)) if r not in preds]
    if missing and not allow_missing:
        i, k = gt.ann_keys[missing[0]]
        raise EvaluationError(f"{len(missing)} of {len(gt.ann_keys)} ground-truth people have no prediction "
                              f"(first: image {i}, person {gt.person_ids[missing[0]]}); pass --allow-missing to skip them")
    rows = np.array(sorted(preds))
    J = len(gt.joint_names)
    P = []
    for r in rows:
        p = preds[r]
        if gt.kind == "3d":
            p = _select_3d(p, J, r)
        elif p.shape[0] != 17:
            raise EvaluationError(f"prediction for image {gt.ann_keys[r][0]} has {p.shape[0]} keypoints, COCO has 17")
        P.append(p[:, :gt.joints.shape[2]])
    P = np.array(P)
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
    result = {"kind": gt.kind, "joints": list(gt.joint_names), "people": int(len(rows)), "missing": len(missing),
              "all": summary(labelled),
              "visibility": {"visible": summary(vis == 2), "hidden_by_blanket": summary(hb),
                             "hidden_by_body": summary(hd & ~hb), "outside_image": summary(vis == 0)},
              "coverage": {}, "sequence": {},
              "per_joint": {n: summary(np.broadcast_to(column == j, vis.shape)) for j, n in enumerate(gt.joint_names)}}
    cov = gt.coverage[rows]
    for lo, hi in zip(COVERAGE_BINS[:-1], COVERAGE_BINS[1:]):
        result["coverage"][f"{lo:.1f}-{min(hi, 1.0):.1f}"] = people((cov >= lo) & (cov < hi))
    if np.isnan(cov).any():
        result["coverage"]["unknown"] = people(np.isnan(cov))
    seqs = np.array([gt.sequence[r] for r in rows])
    for name in sorted(set(seqs)):
        result["sequence"][name] = people(seqs == name)
    if gt.kind == "3d":
        result["pck_curve_mm"] = {"thresholds": AUC_MM.tolist(), "pck": [pck(P, G, t, visible=labelled) for t in AUC_MM]}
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
    raise EvaluationError(f"prediction row {r}: {n} joints, but --joints {'h36m14' if J == 14 else 'smpl24'} "
                          f"needs {'17 (Human3.6M) or 14' if J == 14 else '24 (SMPL)'}")


# -- outputs -------------------------------------------------------------------------------
def flat_rows(result: dict) -> list[dict]:
    rows = [{"group": "all", "subset": "all", **result["all"]}]
    for group in ("visibility", "coverage", "sequence", "per_joint"):
        rows += [{"group": group, "subset": k, **v} for k, v in result[group].items()]
    return rows


def write_outputs(result: dict, out: Path) -> list[Path]:
    from blanketgen.atomic import atomic_file, write_json_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "metrics.json", result)
    rows = flat_rows(result)
    cols = ["group", "subset"] + sorted({k for r in rows for k in r} - {"group", "subset"})
    with atomic_file(out / "metrics.csv") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return [out / "metrics.json", out / "metrics.csv", *_plots(result, out)]


def _plots(result: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "mpjpe_mm" if result["kind"] == "3d" else "nme"
    bins = [(k, v) for k, v in result["coverage"].items() if v.get("joints")]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.bar([k for k, _ in bins], [v[key] for _, v in bins], color="#3b7dd8", label=key.replace("_", " "))
    if result["kind"] == "3d":
        ax.plot([k for k, _ in bins], [v["pa_mpjpe_mm"] for _, v in bins], "o-", color="#d8573b", label="PA-MPJPE")
    for i, (_, v) in enumerate(bins):
        ax.annotate(f"n={v['people']}", (i, v[key]), ha="center", va="bottom", fontsize=8)
    ax.set_xlabel("blanket coverage of the person's silhouette")
    ax.set_ylabel("mm" if result["kind"] == "3d" else "error / bbox size")
    ax.set_title("error by blanket coverage")
    ax.legend()
    fig.tight_layout()
    p1 = out / "error_by_coverage.png"
    fig.savefig(p1, dpi=120)
    plt.close(fig)

    curve = result.get("pck_curve_mm") or result["pck_curve_bbox"]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(curve["thresholds"], curve["pck"], "-", color="#3b7dd8")
    ax.set_xlabel("threshold (mm)" if result["kind"] == "3d" else "threshold (fraction of bbox size)")
    ax.set_ylabel("PCK")
    ax.set_ylim(0, 1)
    ax.set_title("PCK curve")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p2 = out / "pck_curve.png"
    fig.savefig(p2, dpi=120)
    plt.close(fig)
    return [p1, p2]
