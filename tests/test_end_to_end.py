"""The README's commands on tiny inputs: demo and augment, through the console entry point."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pycocotools.coco import COCO

from blanketgen.cli import main

pytestmark = pytest.mark.slow


def _coco(path: Path) -> COCO:
    return COCO(str(path))


def test_demo_writes_a_drop_in_3dpw_root(demo_out):
    ann = demo_out / "augmented" / "json" / "3DPW_test.json"
    db = _coco(ann)
    assert len(db.imgs) == 3 and len(db.anns) == 3
    for img in db.imgs.values():
        # HybrIK's path rule: root/imageFiles/<sequence>/<file_name>.
        path = demo_out / "augmented" / "imageFiles" / img["sequence"] / img["file_name"]
        assert path.exists(), path
        assert Image.open(path).size == (img["width"], img["height"]) == (90, 160)
        assert img["sequence"] == "test/knee_bend"
        assert (
            demo_out / "source" / "imageFiles" / img["source_sequence"] / f"image_{img['source_frame']:05d}.jpg"
        ).exists()
    a = next(iter(db.anns.values()))
    assert len(a["smpl_param"]["shape"]) == 10 and len(a["smpl_param"]["pose"]) == 72
    assert np.array(a["h36m_joints"]).shape == (17, 3) and np.array(a["smpl_joint_cam"]).shape == (24, 3)
    # smpl_joint_img is the projection of smpl_joint_cam, depth in metres.
    img = db.imgs[a["image_id"]]
    jc, ji = np.array(a["smpl_joint_cam"]), np.array(a["smpl_joint_img"])
    f, c = img["cam_param"]["focal"], img["cam_param"]["princpt"]
    assert np.allclose(ji[:, 0], f[0] * jc[:, 0] / jc[:, 2] + c[0]) and np.allclose(ji[:, 2], jc[:, 2])
    assert not (demo_out / "augmented" / "json" / "3DPW_test.json.pt").exists()
    # Blanket visibility per SMPL joint: the knees and ankles lie under the blanket, the head not.
    hidden = np.array([a["smpl_joint_hidden_by_blanket"] for a in db.anns.values()])
    assert hidden.shape == (3, 24)
    assert hidden[:, [4, 5, 7, 8]].all() and not hidden[:, 15].any()
    by_body = np.array([a["smpl_joint_hidden_by_body"] for a in db.anns.values()])
    assert not by_body[:, 15].any()  # seen from above, the face does not hide the head joint


def test_demo_joints_are_smpl_kinematics_not_the_body_models_own(demo_out):
    """What real 3DPW has: jointPositions = SMPL's kinematics of the poses (here on SMPL's
    neutral skeleton, by the tests' own FK), so the body fit is measured, not assumed."""
    from blanketgen.body.skeleton import SMPL_NEUTRAL_REST
    from blanketgen.datasets.pw3d import read_sequence

    from conftest import smpl_fk

    seq = read_sequence(demo_out / "source" / "sequenceFiles" / "test" / "knee_bend.pkl")
    joints = smpl_fk(seq.subjects[0].poses, seq.subjects[0].trans, SMPL_NEUTRAL_REST)
    assert np.abs(seq.subjects[0].joints_world - joints).max() < 1e-6


def test_demo_blanket_changes_the_frames(demo_out):
    db = json.loads((demo_out / "augmented" / "json" / "3DPW_test.json").read_text())
    img = db["images"][0]
    after = np.asarray(Image.open(demo_out / "augmented" / "imageFiles" / img["sequence"] / img["file_name"]), float)
    before = np.asarray(Image.open(demo_out / "source" / "imageFiles" / "knee_bend" / "image_00000.jpg"), float)
    changed = np.abs(after - before).max(axis=-1) > 40
    assert 0.05 < changed.mean() < 0.8  # a blanket over part of the picture, not a blank frame


def test_demo_preview_is_written(demo_out):
    sheet = demo_out / "preview" / "contact_sheet_test.png"
    assert Image.open(sheet).size[0] == 3 * 90 + 2 * 4  # original | augmented | labels
    mp4s = list((demo_out / "preview").glob("*.mp4"))
    assert mp4s and mp4s[0].stat().st_size > 1000


def test_demo_coco_keypoints_label_the_blanket_and_self_evaluate_to_ap_one(demo_out):
    from pycocotools.cocoeval import COCOeval

    from blanketgen.annotate.coco import decode

    path = demo_out / "augmented" / "json" / "coco_keypoints_test.json"
    gt = _coco(path)
    hybrik = json.loads((demo_out / "augmented" / "json" / "3DPW_test.json").read_text())
    assert sorted(gt.imgs) == sorted(im["id"] for im in hybrik["images"])  # the same image ids
    for img in gt.imgs.values():
        assert (demo_out / "augmented" / "imageFiles" / img["file_name"]).exists()
    anns = list(gt.anns.values())
    v = np.array([a["keypoints"][2::3] for a in anns])
    # The subject lies on its back under the blanket from the chest down, seen from above:
    # knees and ankles (COCO 13-16) hidden by the blanket, the face (0-2) visible.
    assert (v[:, 13:17] == 1).all() and (v[:, :3] == 2).all()
    assert all({"left_knee", "right_ankle"} <= set(a["hidden_by_blanket"]) for a in anns)
    for a in anns:
        visible, blanket = decode(a["segmentation"]), decode(a["blanket_segmentation"])
        assert visible.shape == (160, 90) and not (visible & blanket).any()
        assert visible.sum() + blanket.sum() == a["area"]  # the silhouette, split in two
        assert a["blanket_coverage"] == pytest.approx(blanket.sum() / a["area"], abs=1e-4)
        assert 0.3 < a["blanket_coverage"] < 0.95
    dets = [{"image_id": a["image_id"], "category_id": 1, "keypoints": a["keypoints"], "score": 1.0} for a in anns]
    ev = COCOeval(gt, gt.loadRes(dets), "keypoints")
    ev.evaluate(), ev.accumulate(), ev.summarize()
    assert ev.stats[0] == pytest.approx(1.0)
    # The same visibility in the HybrIK json, HybrIK's own keys untouched.
    h = hybrik["annotations"][0]
    assert np.array(h["smpl_joint_visibility"])[[4, 5, 7, 8]].tolist() == [1, 1, 1, 1]
    assert len(h["smpl_param"]["pose"]) == 72


def test_preview_command_draws_one_video(demo_out, tmp_path, capsys):
    db = json.loads((demo_out / "augmented" / "json" / "coco_keypoints_test.json").read_text())
    video = db["images"][0]["video"]
    mp4 = tmp_path / "one.mp4"
    assert main(["preview", str(demo_out / "augmented"), "--video", video, "--out", str(mp4)]) == 0
    assert mp4.stat().st_size > 1000
    assert main(["preview", str(demo_out / "augmented"), "--split", "train"]) == 2
    assert "coco_keypoints_train.json" in capsys.readouterr().err


def test_augment_refuses_a_foreign_output_folder(tmp_path, fixture_root, capsys):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    rc = main(["augment", "--pw3d-root", str(fixture_root), "--out", str(foreign), "--quiet"])
    assert rc == 2
    assert (foreign / "thesis.tex").read_text() == "precious"
    assert "not made by BlanketGen" in capsys.readouterr().err


def test_augment_rejects_bad_config_naming_the_field(tmp_path, fixture_root, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("cloth:\n  blender:\n    quality: 0\n")
    rc = main(["augment", "--pw3d-root", str(fixture_root), "--out", str(tmp_path / "o"), "--config", str(cfg)])
    assert rc == 2 and "cloth.blender.quality" in capsys.readouterr().err


@pytest.mark.anny
def test_the_default_path_is_fast_and_a_folder_resumes_only_on_its_own_path(tmp_path, fixture_root, capsys):
    """No --backend: newton's cloth and the raster renderer; the path is in the config hash,
    so the same folder refuses --backend blender rather than mixing two paths' frames."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text("cloth:\n  grid_quads: 12\nschedule:\n  settle_frames: 4\n")
    out = tmp_path / "o"
    args = ["augment", "--pw3d-root", str(fixture_root), "--out", str(out), "--config", str(cfg)]
    assert main([*args, "--max-frames", "2", "--quiet"]) == 0
    config = json.loads((out / "segments.json").read_text())["config"]
    assert (config["cloth"]["backend"], config["render"]["backend"]) == ("newton", "raster")
    assert json.loads((out / "json" / "3DPW_train.json").read_text())["images"]
    before = (out / "segments.json").read_bytes()
    capsys.readouterr()
    assert main([*args, "--backend", "blender", "--max-frames", "2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "cloth.backend" in err and "render.backend" in err
    assert (out / "segments.json").read_bytes() == before
    assert main(["demo", "--out", str(tmp_path / "d"), "--backend", "seed"]) == 2
    assert "'seed' is not one of 'blender', 'fast'" in capsys.readouterr().err


@pytest.mark.anny
def test_batched_newton_segments_give_the_frames_of_segments_simulated_alone(tmp_path, monkeypatch):
    from blanketgen.newton.cloth import NewtonCloth

    from conftest import snapshot, write_fixture

    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=3, size=(48, 64), subjects=2)
    sizes = []
    real = NewtonCloth.simulate_batch

    def spy(self, jobs, callbacks=None):
        sizes.append(len(jobs))
        return real(self, jobs, callbacks)

    monkeypatch.setattr(NewtonCloth, "simulate_batch", spy)
    outs = {}
    for k in (1, 2):
        cfg = tmp_path / f"c{k}.yaml"
        cfg.write_text(f"cloth:\n  grid_quads: 10\n  batch_segments: {k}\nschedule:\n  settle_frames: 3\n")
        outs[k] = tmp_path / f"o{k}"
        assert (
            main(
                [
                    "augment",
                    "--pw3d-root",
                    str(root),
                    "--out",
                    str(outs[k]),
                    "--config",
                    str(cfg),
                    "--backend",
                    "fast",
                    "--quiet",
                ]
            )
            == 0
        )
    assert sizes == [1, 1, 2]  # alone: a call per subject's segment; batched: both in one model
    assert snapshot(outs[1]) == snapshot(outs[2])


@pytest.mark.anny
def test_augment_interpolates_short_camera_gaps_and_cuts_long_ones(tmp_path):
    from conftest import write_fixture

    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=10, size=(48, 64), valid=[1, 1, 0, 1, 1, 0, 0, 0, 1, 1])
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "camera:\n  max_gap_frames: 1\ncloth:\n  grid_quads: 20\nschedule:\n  settle_frames: 4\nrender:\n  samples: 1\n"
    )
    out = tmp_path / "out"
    assert main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    db = json.loads((out / "json" / "3DPW_train.json").read_text())
    by_frame = {im["source_frame"]: im for im in db["images"]}
    assert not {5, 6, 7} & set(by_frame)  # the long gap is never written
    assert by_frame[2]["camera_interpolated"] and not by_frame[1]["camera_interpolated"]
    assert {a["image_id"] for a in db["annotations"]} >= {by_frame[2]["id"]}  # ground truth there too
    seg = json.loads((out / "segments.json").read_text())["segments"]
    assert [s["start"] for s in seg] == [0, 8]  # a new video after the gap, not a frozen camera across it
    assert (seg[0]["end"], seg[0]["camera_interpolated"]) == (5, 1)


@pytest.mark.anny
def test_report_counts_what_was_kept_and_why(tmp_path, capsys):
    from conftest import write_fixture

    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=8, size=(48, 64), subjects=2, valid=[1, 1, 1, 0, 0, 0, 1, 1])
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "camera:\n  max_gap_frames: 2\ncloth:\n  grid_quads: 16\nschedule:\n  settle_frames: 3\n  min_segment_stride: 2\nrender:\n  samples: 1\n"
    )
    out = tmp_path / "out"
    assert main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    rep = json.loads((out / "report.json").read_text())
    tot = rep["totals"]
    assert tot["frames_in"] == 16  # two subjects x 8 frames
    assert tot["dropped"]["no_usable_camera"] == 6  # the 3-frame gap, for each subject
    assert tot["frames_written"] + sum(tot["dropped"].values()) == tot["frames_in"]  # every frame accounted for
    assert rep["dissertation"]["frames_kept"] == 96399
    db = json.loads((out / "json" / "3DPW_train.json").read_text())
    assert {a["person_id"] for a in db["annotations"]} == {0, 1}  # both subjects annotated
    assert {im["video"].split("_p")[1][0] for im in db["images"]} == {"0", "1"}  # each subject its own videos
    assert main(["report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "23691" in printed and "run" in printed  # our totals beside the dissertation's
