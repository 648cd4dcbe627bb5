"""`blanketgen baseline`: BlazePose on the demo's frames, the scoring of a plugged-in model
checked by hand, detector misses counted as wrong, results COCOeval reads."""

import json

import numpy as np
import pytest
from PIL import Image
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from blanketgen.cli import main
from blanketgen.hpe.baseline import run_baseline
from blanketgen.hpe.models import crop

pytestmark = pytest.mark.slow


def _coco(demo_out) -> dict:
    return json.loads((demo_out / "augmented" / "json" / "coco_keypoints_test.json").read_text())


def test_blazepose_lands_on_the_labelled_joints_of_the_original_frames(demo_out):
    """Our labels come from the mesh's projection; BlazePose reads pixels. On the unblanketed
    originals they agree within 5 % of the bbox (the crop's offset put back right), and the
    blanket costs BlazePose accuracy on the joints it hides."""
    summary = json.loads((demo_out / "augmented" / "baseline" / "baseline.json").read_text())
    orig, aug = summary["results"]["original"], summary["results"]["augmented"]
    assert summary["miss_rate"] == {"original": 0.0, "augmented": 0.0}
    assert orig["all"]["pck@0.1"] >= 0.9 and orig["all"]["nme"] < 0.05
    hidden_o, hidden_a = orig["visibility"]["hidden_by_blanket"], aug["visibility"]["hidden_by_blanket"]
    assert hidden_a["joints"] == hidden_o["joints"] > 0
    assert hidden_a["nme"] > hidden_o["nme"]


def test_a_plugged_in_model_is_scored_as_counted_by_hand(demo_out, tmp_path, capsys):
    dest = tmp_path / "base"
    assert (
        main(
            [
                "baseline",
                str(demo_out / "augmented"),
                "--out",
                str(dest),
                "--model",
                "pose_stubs:bbox_centre",
                "--quiet",
            ]
        )
        == 0
    )
    assert "pck@0.05" in capsys.readouterr().out
    doc = _coco(demo_out)
    hits, found, total = {0.05: 0, 0.1: 0}, 0, 0
    for a in doc["annotations"]:
        kp = np.array(a["keypoints"], float).reshape(17, 3)
        x, y, w, h = a["bbox"]
        d = np.linalg.norm(kp[:, :2] - [x + w / 2, y + h / 2], axis=1) / max(w, h)
        labelled = kp[:, 2] > 0
        for t in hits:
            hits[t] += int((d[labelled] < t).sum())
        total += int(labelled.sum())
        found += 1
    summary = json.loads((dest / "baseline.json").read_text())
    for variant in ("original", "augmented"):  # the model ignores the image: both the same
        res = summary["results"][variant]["all"]
        assert res["joints"] == total
        assert res["pck@0.05"] == pytest.approx(hits[0.05] / total)
        assert res["pck@0.1"] == pytest.approx(hits[0.1] / total)
        results = json.loads((dest / f"coco_results_{variant}_test.json").read_text())
        assert len(results) == found
        gt = COCO(str(demo_out / "augmented" / "json" / "coco_keypoints_test.json"))
        ev = COCOeval(gt, gt.loadRes(results), "keypoints")  # the client that reads COCO results
        ev.evaluate(), ev.accumulate(), ev.summarize()
        assert 0.0 <= ev.stats[0] < 0.5
    assert (dest / "baseline.png").stat().st_size > 1000


def test_people_the_model_does_not_find_count_as_wrong(demo_out, tmp_path):
    """A model blind on the blanketed frames: every augmented person missed, so PCK 0 there
    and no NME; the originals unaffected; the results file lists nobody."""
    source = demo_out / "source" / "imageFiles" / "knee_bend"
    originals = [np.asarray(Image.open(p).convert("RGB")) for p in sorted(source.glob("*.jpg"))]

    def blind_under_blankets(rgb, bbox):
        if not any(o.shape == rgb.shape and np.array_equal(o, rgb) for o in originals):
            return None
        x, y, w, h = bbox
        return np.tile([x + w / 2, y + h / 2, 0.9], (17, 1))

    run = run_baseline(demo_out / "augmented", tmp_path, "test", blind_under_blankets, "blind")
    people = len(_coco(demo_out)["annotations"])
    assert run.missed == {"original": 0, "augmented": people}
    aug, orig = run.results["augmented"]["all"], run.results["original"]["all"]
    assert aug["pck@0.1"] == 0.0 and aug["nme"] is None and aug["missed"] == aug["joints"]
    assert orig["missed"] == 0 and orig["nme"] is not None
    assert json.loads((tmp_path / "coco_results_augmented_test.json").read_text()) == []


def test_baseline_errors_name_what_is_missing(demo_out, tmp_path, capsys):
    assert main(["baseline", str(demo_out / "augmented"), "--out", str(tmp_path), "--split", "train"]) == 2
    assert "coco_keypoints_train.json" in capsys.readouterr().err
    assert main(["baseline", str(demo_out / "augmented"), "--out", str(tmp_path), "--source-root", str(tmp_path)]) == 2
    assert "no imageFiles/" in capsys.readouterr().err
    assert main(["baseline", str(demo_out / "augmented"), "--out", str(tmp_path), "--model", "nowhere"]) == 2
    assert "MODULE:FUNC" in capsys.readouterr().err
    assert (
        main(["baseline", str(demo_out / "augmented"), "--out", str(tmp_path), "--model", "pose_stubs:sixteen_points"])
        == 2
    )
    err = capsys.readouterr().err
    assert "(17, 3)" in err and "image_00000.jpg" in err


def test_crop_pads_outside_the_image_and_keeps_pixels_in_place():
    rgb = np.arange(20 * 30 * 3, dtype=np.uint8).reshape(20, 30, 3)
    patch, corner = crop(rgb, (-5.0, 2.0, 10.0, 8.0), scale=1.0)
    assert patch.shape == (10, 10, 3)
    x0, y0 = corner.astype(int)
    assert (x0, y0) == (-5, 1)
    assert (patch[:, :5] == 0).all()  # left of the image: black
    assert np.array_equal(patch[:, 5:], rgb[y0 : y0 + 10, 0:5])
