"""SLP as an evaluation set: a fixture in SLP's own layout (1-based MATLAB labels written with
scipy's savemat), scored against values worked out by hand."""

import json

import numpy as np
import pytest
import scipy.io
from PIL import Image

from blanketgen.cli import main
from blanketgen.datasets.slp import CONDITIONS, SLPError, read_samples, select_subjects
from blanketgen.metrics.slp import coco_to_lsp

# One frame's LSP-14 labels, 0-based px: x spans 10..60 and y 10..40 (box side 50); the
# thorax (30, 30), the shoulders' midpoint, and head top (30, 10) are 20 px apart (PCKh@0.5
# limit: 10 px).
FRAME = np.array(
    [
        [10, 40],
        [15, 40],
        [20, 35],
        [40, 35],
        [45, 40],
        [60, 40],
        [12, 20],
        [18, 25],
        [24, 30],
        [36, 30],
        [42, 25],
        [48, 20],
        [30, 30],
        [30, 10],
    ],
    dtype=np.float64,
)
SIZE = (72, 56)  # tiny frames (w, h); SLP's are 576 x 1024


def _subject(root, subject: str, frames: list[np.ndarray], occluded: np.ndarray | None = None) -> None:
    """A subject folder as SLP ships it: joints_gt (3, 14, frames), 1-based, and the PNGs."""
    folder = root / subject
    gt = np.zeros((3, 14, len(frames)))
    for f, joints in enumerate(frames):
        gt[:2, :, f] = joints.T + 1.0
    if occluded is not None:
        gt[2] = occluded.T
    folder.mkdir(parents=True)
    scipy.io.savemat(folder / "joints_gt_RGB.mat", {"joints_gt": gt})
    for cond in CONDITIONS:
        (folder / "RGB" / cond).mkdir(parents=True)
        for f in range(len(frames)):
            Image.new("RGB", SIZE, (40 * f, 90, 140)).save(folder / "RGB" / cond / f"image_{f + 1:06d}.png")


@pytest.fixture
def slp_root(tmp_path):
    root = tmp_path / "SLP"
    occ = np.zeros((2, 14))
    occ[1, [0, 5]] = 1  # the second frame's ankles flagged
    _subject(root, "danaLab/00001", [FRAME, FRAME + [2, 3]], occ)
    _subject(root, "danaLab/00091", [FRAME])
    _subject(root, "simLab/00001", [FRAME])
    return root


def test_the_reader_lists_every_frame_with_0_based_joints(slp_root):
    samples = read_samples(slp_root, select_subjects(slp_root))
    assert len(samples) == (2 + 1 + 1) * 3
    s = samples[1]
    assert (s.subject, s.condition, s.frame) == ("danaLab/00001", "uncover", 2)
    assert s.image == slp_root / "danaLab" / "00001" / "RGB" / "uncover" / "image_000002.png"
    assert s.key == "danaLab/00001/RGB/uncover/image_000002.png"
    # the .mat says (13, 44) for the right ankle of frame 2 (1-based): 0-based (12, 43)
    assert s.joints[0].tolist() == [12.0, 43.0] and s.joints[13].tolist() == [32.0, 13.0]
    assert s.occluded.tolist() == [True, False, False, False, False, True] + [False] * 8
    assert s.visible.sum() == 12


def test_subjects_and_split_select_slps_folders(slp_root):
    assert select_subjects(slp_root) == ["danaLab/00001", "danaLab/00091", "simLab/00001"]
    assert select_subjects(slp_root, split="train") == ["danaLab/00001"]
    assert select_subjects(slp_root, split="test") == ["danaLab/00091", "simLab/00001"]
    assert select_subjects(slp_root, "danaLab/2-95,simLab") == ["danaLab/00091", "simLab/00001"]
    with pytest.raises(SLPError, match="--subjects danaLab/5: no such subject"):
        select_subjects(slp_root, "danaLab/5")


def test_the_coco_pose_maps_onto_lsp_by_the_stated_rule():
    coco = np.array([[i, 100 + i, 0.9] for i in range(17)], dtype=np.float64)
    lsp = coco_to_lsp(coco)
    # ankles, knees, hips (right first), then wrists, elbows, shoulders: COCO 16 14 12 11 13 15 10 8 6 5 7 9
    assert lsp[:12, 0].tolist() == [16, 14, 12, 11, 13, 15, 10, 8, 6, 5, 7, 9]
    assert lsp[12].tolist() == [5.5, 105.5]  # thorax: the shoulders' midpoint
    # head top: nose (0, 100) + 0.75 x (nose - thorax) = (0 - 4.125, 100 - 4.125)
    assert lsp[13].tolist() == [-4.125, 95.875]


def _entry(key: str, joints: np.ndarray) -> dict:
    return {"image_id": key, "keypoints": np.c_[joints, np.ones(len(joints))].ravel().tolist(), "score": 1.0}


def test_evaluate_scores_predictions_as_worked_by_hand(slp_root, tmp_path, capsys):
    """uncover: the right ankle 10 px off (exactly PCKh's limit: correct), the right knee
    10.5 px (wrong), the rest exact; cover1: nothing found; cover2: a COCO-17 pose whose
    mapping lands on the labels."""
    off = FRAME.copy()
    off[0, 0] += 10.0
    off[1, 1] += 10.5
    nose = (FRAME[13] + 0.75 * FRAME[12]) / 1.75  # so that nose + 0.75 (nose - thorax) = head top
    coco = np.zeros((17, 2))
    coco[[16, 14, 12, 11, 13, 15, 10, 8, 6, 5, 7, 9]] = FRAME[:12]
    coco[0] = nose
    key = "danaLab/00091/RGB/{}/image_000001.png"
    pred = tmp_path / "pred.json"
    pred.write_text(json.dumps([_entry(key.format("uncover"), off), _entry(key.format("cover2"), coco)]))
    out = tmp_path / "eval"
    args = ["evaluate", "--dataset", "slp", str(slp_root), "--predictions", str(pred), "--out", str(out)]
    assert main([*args, "--subjects", "danaLab/91"]) == 0
    printed = capsys.readouterr().out
    assert "pckh@0.5" in printed and "cover2" in printed
    table = json.loads((out / "slp_metrics.json").read_text())
    unc, cov1, cov2 = (table["conditions"][c] for c in CONDITIONS)
    assert unc["pckh@0.5"] == pytest.approx(13 / 14)
    assert unc["pck@0.1"] == unc["pck@0.05"] == pytest.approx(12 / 14)  # 5 px and 2.5 px of the 50 px side
    assert unc["nme"] == pytest.approx((10 + 10.5) / 50 / 14)
    assert unc["per_joint"]["right_ankle"]["pckh@0.5"] == 1.0 and unc["per_joint"]["right_knee"]["pckh@0.5"] == 0.0
    assert (cov1["missed"], cov1["pckh@0.5"], cov1["nme"]) == (1, 0.0, None)
    assert cov2["pckh@0.5"] == 1.0 and cov2["nme"] == pytest.approx(0.0, abs=1e-12)
    assert table["all"]["pckh@0.5"] == pytest.approx((13 + 0 + 14) / 42)


def test_baseline_runs_a_plugged_in_model_on_the_three_conditions(slp_root, tmp_path, capsys):
    """``pose_stubs:bbox_centre`` puts every joint at the centre of the box it is given: the
    labels' box (10..60, 10..40), centre (35, 25)."""
    dest = tmp_path / "base"
    argv = ["baseline", "--dataset", "slp", str(slp_root), "--out", str(dest), "--model", "pose_stubs:bbox_centre"]
    assert main([*argv, "--subjects", "danaLab/91,simLab", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert all(c in printed for c in CONDITIONS) and "pckh@0.5" in printed
    table = json.loads((dest / "slp_baseline.json").read_text())
    dist = np.hypot(FRAME[:, 0] - 35, FRAME[:, 1] - 25)
    for c in CONDITIONS:
        g = table["conditions"][c]
        assert (g["images"], g["missed"]) == (2, 0)
        assert g["pckh@0.5"] == pytest.approx(np.mean(dist <= 10))
        assert g["pck@0.1"] == pytest.approx(np.mean(dist < 5))
        assert g["nme"] == pytest.approx(dist.mean() / 50)
    # the predictions it wrote score the same through evaluate
    assert main(["evaluate", "--dataset", "slp", str(slp_root), "--predictions", str(dest / "slp_predictions.json"),
                 "--split", "test", "--out", str(tmp_path / "ev")]) == 0  # fmt: skip
    again = json.loads((tmp_path / "ev" / "slp_metrics.json").read_text())
    assert again["conditions"] == table["conditions"]


def test_a_bad_mat_or_a_missing_frame_is_one_line_naming_the_file(slp_root, tmp_path, capsys):
    pred = tmp_path / "p.json"
    pred.write_text("[]")
    mat = slp_root / "simLab" / "00001" / "joints_gt_RGB.mat"
    mat.write_bytes(b"MATLAB 5.0 MAT-file, but cut short")
    assert main(["evaluate", "--dataset", "slp", str(slp_root), "--predictions", str(pred)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(mat) in err.replace("\n", "")
    scipy.io.savemat(mat, {"joints_gt": np.zeros((2, 14, 1))})
    assert main(["evaluate", "--dataset", "slp", str(slp_root), "--predictions", str(pred)]) == 2
    assert "joints_gt has shape (2, 14, 1)" in capsys.readouterr().err
    frame = slp_root / "danaLab" / "00091" / "RGB" / "cover1" / "image_000001.png"
    frame.unlink()
    assert main(["evaluate", "--dataset", "slp", str(slp_root), "--predictions", str(pred), "--split", "train"]) == 2
    assert "no entry matches" in capsys.readouterr().err  # train: danaLab/00001 only, its frames all there
    assert (
        main(["evaluate", "--dataset", "slp", str(slp_root), "--predictions", str(pred), "--subjects", "danaLab"]) == 2
    )
    assert f"{frame}: missing" in capsys.readouterr().err.replace("\n", "")


def test_an_slp_option_without_dataset_slp_is_refused(slp_root, tmp_path, capsys):
    assert main(["evaluate", "--gt", "g.json", "--pred", "p.json", "--subjects", "danaLab"]) == 2
    assert "--subjects does not apply to --dataset output" in capsys.readouterr().err
    assert main(["baseline", "--dataset", "slp", str(slp_root), "--out", str(tmp_path), "--source-root", "r"]) == 2
    assert "--source-root does not apply to --dataset slp" in capsys.readouterr().err
