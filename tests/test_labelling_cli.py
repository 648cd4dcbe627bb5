"""``blanketgen annotate prior`` and ``export`` end to end, on generated recordings of a lying
body whose joints a stub model finds by their markers: the twin fills what the blanket
covers, the export reads in pycocotools and in ``evaluate``, and bad input is one line."""

from __future__ import annotations

import json

import av
import cv2
import numpy as np
import pytest

from blanketgen.cli import main
from blanketgen.labelling.store import AnnotationStore
from pose_stubs import MARKER_GREEN

W, H = 160, 120
BODY = np.array(
    [
        [30, 60],
        [27, 56],
        [27, 64],
        [32, 53],
        [32, 67],
        [48, 45],
        [48, 75],
        [66, 40],
        [66, 80],
        [82, 38],
        [82, 82],
        [95, 52],
        [95, 68],
        [120, 52],
        [120, 68],
        [145, 52],
        [145, 68],
    ],
    float,
)  # fmt: skip  lying along the image, head left; COCO-17 order


def pose(beat: float) -> np.ndarray:
    """The body at a time in beats: the arms sweep, the knees lift, once a beat."""
    p = BODY.copy()
    wave = np.sin(np.pi * beat) ** 2
    p[[9, 10], 0] -= 22 * wave
    p[[7, 8], 0] -= 8 * wave
    p[[13, 14], 1] += np.array([-10, 10]) * wave
    return p


def _background() -> np.ndarray:
    rng = np.random.default_rng(3)
    small = rng.uniform(40, 200, (H // 5, W // 5, 3)).astype(np.float32)
    return np.clip(cv2.resize(small, (W, H), interpolation=cv2.INTER_CUBIC), 0, 254).astype(np.uint8)


def write_recording(folder, frames: int, bpm: float, blanket: bool, size=(W, H)) -> np.ndarray:
    """PNG frames of the body at ``bpm`` (30 fps; beat 0 on frame 0) -> its true keypoints (T, 17, 2)."""
    folder.mkdir(parents=True)
    truth = np.stack([pose(i / 30 * bpm / 60) for i in range(frames)])
    for i, kp in enumerate(truth):
        img = cv2.resize(_background(), size)
        for k, (x, y) in enumerate(np.round(kp).astype(int)):
            img[y - 1 : y + 2, x - 1 : x + 2] = ((k + 1) * 12, MARKER_GREEN, 0)
        if blanket:  # a flat sheet from the hips down
            img[:, 88:] = 128
        cv2.imwrite(str(folder / f"frame_{i:04d}.png"), img[..., ::-1])
    return truth


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    truth = write_recording(d / "covered", 40, 90, blanket=True)
    write_recording(d / "twin", 50, 72, blanket=False)
    return d, truth


@pytest.fixture(scope="module")
def annotated(recordings):
    d, truth = recordings
    ann = d / "covered.sqlite"
    argv = ["annotate", "prior", str(d / "covered"), "--out", str(ann), "--twin", str(d / "twin")]
    assert main([*argv, "--model", "pose_stubs:markers", "--quiet"]) == 0
    return ann, truth


def test_the_twin_fills_the_joints_under_the_blanket(annotated):
    ann, truth = annotated
    with AnnotationStore.open(ann) as s:
        p = s.points()
        meta = s.meta
    assert meta["alignment"] == "dtw" and meta["frames"] == 40 and meta["frame_names"][3] == "frame_0003.png"
    assert (p.source[:, :11] == "model").all() and not p.hidden[:, :11].any()
    assert (p.source[:, 11:] == "twin").all() and p.hidden[:, 11:].all()
    err = np.linalg.norm(p.xy - truth, axis=2)
    assert err[:, :11].max() < 1.0 and err[:, 11:].max() < 3.0, err.max(axis=0)
    assert (p.confidence[:, 11:] < p.confidence[:, :11].min()).all()  # a transfer is less sure than a sighting


def test_the_export_loads_in_pycocotools_and_evaluate_reads_it_as_ground_truth(annotated, tmp_path, capsys):
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    ann, truth = annotated
    out = tmp_path / "coco.json"
    assert main(["annotate", "export", str(ann), "--out", str(out)]) == 0
    coco = COCO(str(out))
    assert len(coco.getImgIds()) == 40 and coco.loadCats(1)[0]["keypoints"][0] == "nose"
    a = coco.loadAnns(coco.getAnnIds(imgIds=[5]))[0]
    kp = np.array(a["keypoints"]).reshape(17, 3)
    assert (kp[:11, 2] == 2).all() and (kp[11:, 2] == 1).all() and "left_ankle" in a["hidden_by_blanket"]
    assert np.linalg.norm(kp[:11, :2] - truth[4, :11], axis=1).max() < 1.0
    results = [{"image_id": x["image_id"], "category_id": 1, "keypoints": x["keypoints"], "score": 1.0}
               for x in json.loads(out.read_text())["annotations"]]  # fmt: skip
    ev = COCOeval(coco, coco.loadRes(results), "keypoints")
    ev.evaluate(), ev.accumulate(), ev.summarize()
    assert ev.stats[0] == pytest.approx(1.0)  # the annotation scored against itself
    shifted = [
        {**r, "keypoints": [v + 3.0 if k % 3 == 0 else v for k, v in enumerate(r["keypoints"])]} for r in results
    ]
    pred = tmp_path / "pred.json"
    pred.write_text(json.dumps(shifted))
    capsys.readouterr()
    assert main(["evaluate", "--gt", str(out), "--pred", str(pred), "--out", str(tmp_path / "eval")]) == 0
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert metrics["kind"] == "2d" and metrics["people"] == 40
    assert metrics["visibility"]["hidden_by_blanket"]["joints"] == 6 * 40  # v = 1 read as under the blanket
    sides = [max(x["bbox"][2:]) for x in json.loads(out.read_text())["annotations"]]
    assert metrics["all"]["nme"] == pytest.approx(np.mean([3.0 / s for s in sides]))  # the 3 px shift, per box


@pytest.mark.parametrize("case", ["missing twin", "video with no frames", "twin of another size"])
def test_bad_input_is_one_line_naming_the_file(recordings, tmp_path, capsys, case):
    d, _ = recordings
    rec, twin = d / "covered", tmp_path / "twin"
    if case == "video with no frames":
        rec = tmp_path / "empty.mp4"
        with av.open(str(rec), mode="w") as c:
            s = c.add_stream("libx264", rate=30)
            s.width, s.height, s.pix_fmt = W, H, "yuv420p"
        twin = d / "twin"
    elif case == "twin of another size":
        write_recording(twin, 3, 72, blanket=False, size=(W + 32, H))
    out = tmp_path / "a.sqlite"
    capsys.readouterr()
    argv = ["annotate", "prior", str(rec), "--out", str(out), "--twin", str(twin), "--model", "pose_stubs:markers"]
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    named = rec if case == "video with no frames" else twin
    assert len(err.splitlines()) == 1 and str(named) in err, err
    assert not out.exists()
