"""The README's commands on tiny inputs: demo and augment, through the console entry point."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from pycocotools.coco import COCO

from blanketgen.cli import main

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--frames", "3", "--size", "90x160", "--samples", "2", "--quiet"]) == 0
    return out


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
        assert (demo_out / "source" / "imageFiles" / img["source_sequence"] / f"image_{img['source_frame']:05d}.jpg").exists()
    a = next(iter(db.anns.values()))
    assert len(a["smpl_param"]["shape"]) == 10 and len(a["smpl_param"]["pose"]) == 72
    assert np.array(a["h36m_joints"]).shape == (17, 3) and np.array(a["smpl_joint_cam"]).shape == (24, 3)
    # smpl_joint_img is the projection of smpl_joint_cam, depth in metres.
    img = db.imgs[a["image_id"]]
    jc, ji = np.array(a["smpl_joint_cam"]), np.array(a["smpl_joint_img"])
    f, c = img["cam_param"]["focal"], img["cam_param"]["princpt"]
    assert np.allclose(ji[:, 0], f[0] * jc[:, 0] / jc[:, 2] + c[0]) and np.allclose(ji[:, 2], jc[:, 2])
    assert not (demo_out / "augmented" / "json" / "3DPW_test.json.pt").exists()


def test_demo_blanket_changes_the_frames(demo_out):
    db = json.loads((demo_out / "augmented" / "json" / "3DPW_test.json").read_text())
    img = db["images"][0]
    after = np.asarray(Image.open(demo_out / "augmented" / "imageFiles" / img["sequence"] / img["file_name"]), float)
    before = np.asarray(Image.open(demo_out / "source" / "imageFiles" / "knee_bend" / "image_00000.jpg"), float)
    changed = np.abs(after - before).max(axis=-1) > 40
    assert 0.05 < changed.mean() < 0.8  # a blanket over part of the picture, not a blank frame


def test_demo_preview_is_written(demo_out):
    sheet = demo_out / "preview" / "contact_sheet_test.png"
    assert Image.open(sheet).size[0] == 2 * 90 + 4
    mp4s = list((demo_out / "preview").glob("*.mp4"))
    assert mp4s and mp4s[0].stat().st_size > 1000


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
    cfg.write_text("cloth:\n  quality: 0\n")
    rc = main(["augment", "--pw3d-root", str(fixture_root), "--out", str(tmp_path / "o"), "--config", str(cfg)])
    assert rc == 2 and "cloth.quality" in capsys.readouterr().err


def test_augment_skips_frames_without_a_valid_camera(tmp_path):
    from conftest import write_fixture

    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=5, size=(48, 64), valid=[1, 1, 0, 1, 1])
    cfg = tmp_path / "c.yaml"
    cfg.write_text("cloth:\n  settle_frames: 4\n  grid_quads: 20\nrender:\n  samples: 1\n")
    out = tmp_path / "out"
    assert main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    db = json.loads((out / "json" / "3DPW_train.json").read_text())
    frames = sorted(im["source_frame"] for im in db["images"])
    assert 2 not in frames and set(frames) <= {0, 1, 3, 4}
    seg = json.loads((out / "segments.json").read_text())["segments"]
    starts = [s["start"] for s in seg]
    assert 3 in starts  # a new video after the gap, not a frozen camera across it
