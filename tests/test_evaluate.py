"""`blanketgen evaluate`: prediction formats, breakdowns by visibility and coverage, outputs."""

import csv
import json

import numpy as np
import pytest

from blanketgen.body.joints import H36M_EVAL14
from blanketgen.cli import main
from blanketgen.metrics.evaluate import evaluate
from blanketgen.metrics.ground_truth import EvaluationError, load_ground_truth
from blanketgen.metrics.predictions import load_predictions

RNG = np.random.default_rng(3)


def _gt_json(path):
    """3 people in 2 images of 2 sequences; knees and ankles (SMPL 4, 5, 7, 8) under the blanket."""
    images, anns = [], []
    for image_id, (seq, people, cov) in enumerate([("test/a", 2, 0.1), ("test/b", 1, 0.7)]):
        images.append(
            {
                "id": image_id,
                "file_name": f"v{image_id}/image_{image_id:05d}.jpg",
                "sequence": seq,
                "source_sequence": seq.split("/")[1],
                "width": 100,
                "height": 100,
            }
        )
        for p in range(people):
            h36m = RNG.normal(0, 0.3, (17, 3)) + [0, 0, 4]
            vis = [2] * 24
            hidden = [0] * 24
            for j in (4, 5, 7, 8):
                vis[j], hidden[j] = 1, 1
            anns.append(
                {
                    "id": len(anns),
                    "image_id": image_id,
                    "person_id": p,
                    "h36m_joints": h36m.tolist(),
                    "smpl_joint_cam": RNG.normal(0, 0.3, (24, 3)).tolist(),
                    "smpl_joint_visibility": vis,
                    "smpl_joint_hidden_by_blanket": hidden,
                    "smpl_joint_hidden_by_body": [0] * 24,
                    "blanket_coverage": cov + 0.05 * p,
                }
            )
    path.write_text(json.dumps({"images": images, "annotations": anns}))
    return anns, images


# H36M-17 indices of the knees and ankles: L_Knee 2, L_Ankle 3, R_Knee 5, R_Ankle 6.
HIDDEN_H36M = (2, 3, 5, 6)


def _pred(ann, hidden_offset_m=0.01):
    p = np.array(ann["h36m_joints"])
    p = p + [1.0, 2.0, 3.0]  # a global shift: root alignment removes it
    p[list(HIDDEN_H36M)] += [hidden_offset_m, 0, 0]
    return p


def test_hidden_joints_carry_the_error_and_every_format_agrees(tmp_path):
    anns, images = _gt_json(tmp_path / "gt.json")
    gt = load_ground_truth(tmp_path / "gt.json", "h36m14")
    assert gt.joints.shape == (3, 14, 3)

    listed = [{"image_id": a["image_id"], "person_id": a["person_id"], "joints": _pred(a).tolist()} for a in anns]
    (tmp_path / "p.json").write_text(json.dumps(listed))
    res = evaluate(gt, load_predictions(tmp_path / "p.json", gt))
    vis = res["visibility"]
    assert vis["visible"]["mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    assert vis["hidden_by_blanket"]["mpjpe_mm"] == pytest.approx(10.0)
    assert vis["hidden_by_blanket"]["joints"] == 3 * 4
    assert res["all"]["mpjpe_mm"] == pytest.approx(10.0 * 4 / 14)
    assert res["all"]["pck@150mm"] == 1.0 and 0.9 < res["all"]["auc"] < 1.0
    assert res["coverage"]["0.0-0.2"]["people"] == 2 and res["coverage"]["0.6-0.8"]["people"] == 1
    assert set(res["sequence"]) == {"a", "b"}

    # HybrIK's saved result file: 14 root-relative joints, matched by image path, in order.
    saved = []
    for a in anns:
        p = _pred(a)
        p = (p - p[0])[list(H36M_EVAL14)]
        im = images[a["image_id"]]
        saved.append(
            {
                "img_name": f"/data/pw3d/imageFiles/{im['sequence']}/{im['file_name']}",
                "joint_cam": p.tolist(),
                "bbox": [0, 0, 1, 1],
                "root_cam": [0, 0, 4],
            }
        )
    (tmp_path / "hybrik.json").write_text(json.dumps(saved))
    res2 = evaluate(gt, load_predictions(tmp_path / "hybrik.json", gt))
    assert res2["all"]["mpjpe_mm"] == pytest.approx(res["all"]["mpjpe_mm"])

    # npz in millimetres.
    np.savez(
        tmp_path / "p.npz",
        image_id=[a["image_id"] for a in anns],
        person_id=[a["person_id"] for a in anns],
        joints=np.array([_pred(a) * 1000 for a in anns]),
    )
    res3 = evaluate(gt, load_predictions(tmp_path / "p.npz", gt, "mm"))
    assert res3["visibility"]["hidden_by_blanket"]["mpjpe_mm"] == pytest.approx(10.0)
    # A rotated, scaled copy of the truth: PA-MPJPE 0, MPJPE not.
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix()
    rotated = [
        {
            "image_id": a["image_id"],
            "person_id": a["person_id"],
            "joints": (1.1 * np.array(a["h36m_joints"]) @ R.T).tolist(),
        }
        for a in anns
    ]
    (tmp_path / "rot.json").write_text(json.dumps(rotated))
    res4 = evaluate(gt, load_predictions(tmp_path / "rot.json", gt))
    assert res4["all"]["pa_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6) and res4["all"]["mpjpe_mm"] > 50


def test_cli_writes_table_json_csv_and_plots_and_names_missing_predictions(tmp_path, capsys):
    anns, _ = _gt_json(tmp_path / "gt.json")
    listed = [{"image_id": a["image_id"], "person_id": a["person_id"], "joints": _pred(a).tolist()} for a in anns]
    (tmp_path / "p.json").write_text(json.dumps(listed))
    out = tmp_path / "eval"
    assert (
        main(["evaluate", "--gt", str(tmp_path / "gt.json"), "--pred", str(tmp_path / "p.json"), "--out", str(out)])
        == 0
    )
    printed = capsys.readouterr().out
    assert "hidden_by_blanket" in printed and "10.0" in printed
    data = json.loads((out / "metrics.json").read_text())
    assert data["people"] == 3
    rows = list(csv.DictReader((out / "metrics.csv").read_text().splitlines()))
    assert {r["group"] for r in rows} == {"all", "visibility", "coverage", "sequence", "per_joint"}
    for png in ("error_by_coverage.png", "pck_curve.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"

    (tmp_path / "short.json").write_text(json.dumps(listed[:2]))
    assert main(["evaluate", "--gt", str(tmp_path / "gt.json"), "--pred", str(tmp_path / "short.json")]) == 2
    assert "image 1, person 0" in capsys.readouterr().err
    assert (
        main(["evaluate", "--gt", str(tmp_path / "gt.json"), "--pred", str(tmp_path / "short.json"), "--allow-missing"])
        == 0
    )
    (tmp_path / "bad.json").write_text(json.dumps([{"image_id": 0, "joints": [[0, 0]] * 17}]))
    assert main(["evaluate", "--gt", str(tmp_path / "gt.json"), "--pred", str(tmp_path / "bad.json")]) == 2


def test_2d_from_the_coco_json_matches_people_without_ids(tmp_path):
    from blanketgen.annotate.coco import CocoKeypointsJson, person_annotation, write

    js = CocoKeypointsJson()
    js.add_image(0, "x.jpg", 200, 100)
    truth = []
    for cx in (50.0, 150.0):
        kp = np.stack([cx + RNG.uniform(-20, 20, 17), 50 + RNG.uniform(-40, 40, 17)], 1)
        v = np.full(17, 2)
        v[13:] = 1  # knees, ankles under the blanket
        m = np.zeros((100, 200), bool)
        js.add_annotation(
            0, person_annotation(kp, v, [cx - 25, 0, 50, 100], 100.0, m, m, v == 1, np.zeros(17, bool), 0.3)
        )
        truth.append(kp)
    write(tmp_path / "coco.json", js)
    gt = load_ground_truth(tmp_path / "coco.json")
    assert gt.kind == "2d"
    preds = []
    for kp in reversed(truth):  # the other order, and no person ids
        p = kp.copy()
        p[13:] += [3.0, 4.0]  # 5 px off where hidden
        preds.append(
            {
                "image_id": 0,
                "category_id": 1,
                "score": 1.0,
                "keypoints": np.concatenate([p, np.ones((17, 1))], 1).reshape(-1).tolist(),
            }
        )
    (tmp_path / "res.json").write_text(json.dumps(preds))
    res = evaluate(gt, load_predictions(tmp_path / "res.json", gt))
    assert res["visibility"]["visible"]["nme"] == pytest.approx(0.0, abs=1e-3)
    assert res["visibility"]["hidden_by_blanket"]["nme"] == pytest.approx(5.0 / 100.0, abs=1e-3)


def test_bad_ground_truth_is_named():
    with pytest.raises(EvaluationError, match="no such file"):
        load_ground_truth("/nonexistent/gt.json")


def test_an_npz_with_fewer_person_ids_than_predictions_is_refused_by_name(tmp_path):
    anns, _ = _gt_json(tmp_path / "gt.json")
    gt = load_ground_truth(tmp_path / "gt.json", "h36m14")
    np.savez(
        tmp_path / "p.npz",
        image_id=[a["image_id"] for a in anns],
        person_id=[a["person_id"] for a in anns[:-1]],
        joints=np.array([_pred(a) for a in anns]),
    )
    with pytest.raises(EvaluationError, match=r"p\.npz: 3 image ids but 2 person ids"):
        load_predictions(tmp_path / "p.npz", gt)


def test_a_2d_person_with_nan_keypoints_is_missed_wrong_at_every_threshold_and_left_out_of_nme(tmp_path):
    images = [{"id": 0, "file_name": "v/image_00000.jpg", "width": 100, "height": 100, "source_sequence": "s"}]
    kp = [[10.0 + 5 * k, 20.0, 2] for k in range(17)]
    anns = [
        {
            "id": i + 1,
            "image_id": 0,
            "person_id": i,
            "bbox": [0, 0, 100, 50],
            "keypoints": [c for k in kp for c in k],
            "blanket_coverage": 0.5,
        }
        for i in range(2)
    ]
    (tmp_path / "gt.json").write_text(json.dumps({"images": images, "annotations": anns}))
    gt = load_ground_truth(tmp_path / "gt.json")
    exact = np.array(kp, float)[:, :2]
    shifted = exact + [3.0, 4.0]  # 5 px = 0.05 of the 100 px side: a miss at 0.05, a hit at 0.1
    res = evaluate(gt, {0: shifted, 1: np.full((17, 2), np.nan)})["all"]
    assert res["pck@0.1"] == pytest.approx(0.5) and res["pck@0.05"] == 0.0
    assert res["nme"] == pytest.approx(0.05) and res["missed"] == 17
