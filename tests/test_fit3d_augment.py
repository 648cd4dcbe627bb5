"""``augment --dataset fit3d`` end to end on a fixture written in Fit3D's layout: its own small
mp4s, two cameras in front of a standing person (one square on, one 35 degrees round), a
strong Human3.6M lens. The labels' pixels are checked against Fit3D's projection written out
here by hand, the blanket must hide the lower body in both views, and the two views share
one simulation."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import av
import numpy as np
import pytest
from PIL import Image

from blanketgen.cli import main
from blanketgen.testing.fit3d import CAMERAS, INTR, write_fit3d
from blanketgen.testing.fit3d import camera as _camera

FRAMES = 3
LOWER_BODY_SMPL = (1, 2, 4, 5, 7, 8)  # hips, knees, ankles
LOWER_BODY_H36M = (1, 2, 3, 4, 5, 6)
COCO_LOWER_BODY = {11: 4, 12: 1, 13: 5, 14: 2, 15: 6, 16: 3}  # COCO keypoint -> joints3d_25 (left, right)


def fit3d_project(X: np.ndarray, R: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Fit3D's projection (Human3.6M's lens), written from the issue's formula: X_cam = (X - T) R^T;
    x = X_cam[:2] / X_cam[2]; r2 = |x|^2; radial; p' = (p2, p1); tan = x . p'; x' = x (radial + tan)
    + r2 p'; uv = f x' + c."""
    Xc = (X - T) @ R.T
    x = Xc[:, :2] / Xc[:, 2:3]
    r2 = (x**2).sum(axis=1, keepdims=True)
    k1, k2, k3 = INTR["k"][0]
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    p_swapped = np.array([INTR["p"][0][1], INTR["p"][0][0]])
    tan = (x * p_swapped).sum(axis=1, keepdims=True)
    xd = x * (radial + tan) + r2 * p_swapped
    return np.array(INTR["f"][0]) * xd + np.array(INTR["c"][0])


@pytest.mark.slow
@pytest.mark.anny
def test_augment_fit3d_labels_through_the_lens_and_hides_the_lower_body(tmp_path: Path, capsys) -> None:
    root, out = tmp_path / "fit3d", tmp_path / "out"
    write_fit3d(root, FRAMES)
    cfg = tmp_path / "c.yaml"
    cfg.write_text("cloth:\n  grid_quads: 16\nschedule:\n  settle_frames: 4\noutput:\n  layers: true\n")
    args = ["augment", "--dataset", "fit3d", "--root", str(root), "--out", str(out), "--config", str(cfg)]
    assert main([*args, "--backend", "fast", "--subjects", "s03", "--quiet"]) == 0

    joints = np.array(json.loads((root / "train/s03/joints3d_25/squat.json").read_text())["joints3d_25"])
    hybrik = json.loads((out / "json" / "3DPW_train.json").read_text())
    coco = json.loads((out / "json" / "coco_keypoints_train.json").read_text())
    assert "smpl_param" in hybrik["info"]["approximated_fields"]  # SMPL-X's parameters are no SMPL fit
    images = {im["id"]: im for im in hybrik["images"]}
    seen = {camera: 0 for camera in CAMERAS}
    worst, lens_px = 0.0, 0.0
    for ann in hybrik["annotations"]:
        im = images[ann["image_id"]]
        camera = im["source_sequence"].rsplit("_", 1)[1]
        R, centre = _camera(CAMERAS[camera])
        expected = fit3d_project(joints[im["source_frame"]], R, centre)
        got = np.array(ann["dataset_joints_img"])
        assert got.shape == (25, 2)
        worst = max(worst, float(np.abs(got - expected).max()))
        pinhole = ((joints[im["source_frame"]] - centre) @ R.T) @ np.diag([150.0, 151.0, 1.0]).T
        lens_px = max(lens_px, float(np.abs(pinhole[:, :2] / pinhole[:, 2:] + [63.2, 64.9] - expected).max()))
        hidden = [ann["smpl_joint_hidden_by_blanket"][j] for j in LOWER_BODY_SMPL]
        assert hidden == [1] * 6, (camera, im["source_frame"], ann["smpl_joint_hidden_by_blanket"])
        assert (out / "imageFiles" / im["sequence"] / im["file_name"]).is_file()
        seen[camera] += 1
    assert worst < 1.0, worst
    assert lens_px > 3.0  # the lens matters on this fixture: a pinhole would be off by more than the tolerance
    assert seen == {camera: FRAMES for camera in CAMERAS}
    # The subject-action's cameras see one world: its blanket was simulated once for both.
    with sqlite3.connect(out / "manifest.sqlite") as db:
        assert db.execute("SELECT COUNT(*) FROM tasks WHERE kind = 'simulate'").fetchone() == (1,)
    # The same command again resumes: every camera's video is found finished, nothing is redone.
    before = {p: p.read_bytes() for p in sorted((out / "json").glob("*.json"))}
    capsys.readouterr()
    assert main([*args, "--backend", "fast", "--subjects", "s03", "--quiet"]) == 0
    assert "2 videos (1 finished by an earlier run" in capsys.readouterr().err  # the console prints to stderr
    assert {p: p.read_bytes() for p in sorted((out / "json").glob("*.json"))} == before
    with sqlite3.connect(out / "manifest.sqlite") as db:
        assert db.execute("SELECT COUNT(*) FROM tasks WHERE kind = 'segment'").fetchone() == (2,)
    report = json.loads((out / "report.json").read_text())
    assert (report["totals"]["frames_in"], report["totals"]["frames_written"]) == (2 * FRAMES, 2 * FRAMES)
    assert sorted(report["splits"]["train"]["sequences"]) == [f"s03_squat_{c}" for c in sorted(CAMERAS)]
    assert len(coco["annotations"]) == len(hybrik["annotations"])
    coco_images = {im["id"]: im for im in coco["images"]}
    for ann in coco["annotations"]:
        im = coco_images[ann["image_id"]]
        camera = im["source_sequence"].rsplit("_", 1)[1]
        R, centre = _camera(CAMERAS[camera])
        kp = np.array(ann["keypoints"], dtype=float).reshape(17, 3)
        assert (kp[11:, 2] == 1).all(), kp  # COCO's hips, knees, ankles: hidden (v = 1)
        # The body's lower-body joints are the fixture's (anny sized by SMPL's neutral rest,
        # placed from the hips): their keypoints lie where Fit3D's lens puts those joints.
        expected = fit3d_project(joints[im["source_frame"], list(COCO_LOWER_BODY.values())], R, centre)
        assert np.abs(kp[list(COCO_LOWER_BODY), :2] - expected).max() < 1.0

        # The frame: the video's own frame (decoded here in order, no seeking) where the
        # layer is empty, and blanket at the lower body's distorted pixels.
        frame = np.asarray(Image.open(out / "imageFiles" / im["file_name"]).convert("RGB"), dtype=float)
        layer = np.asarray(Image.open((out / "layers" / im["file_name"]).with_suffix(".png")))
        with av.open(str(root / "train/s03/videos" / camera / "squat.mp4")) as c:
            source = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)][im["source_frame"]]
        empty = layer[..., 3] == 0
        assert empty.mean() > 0.2 and np.abs(frame[empty] - source[empty]).mean() < 4.0
        uv = np.rint(fit3d_project(joints[im["source_frame"], list(LOWER_BODY_H36M)], R, centre)).astype(int)
        assert (layer[uv[:, 1], uv[:, 0], 3] > 127).all()
