"""The Fit3D reader on a fixture written in Fit3D's layout: the camera-centre convention, the
lens model against an independent copy of Fit3D's own projection, the SMPL-X rotations."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from blanketgen.datasets.fit3d import list_fit3d, read_fit3d
from blanketgen.datasets.validate import DatasetError
from blanketgen.video import write_video

T_FRAMES = 4
R_WORLD = Rotation.from_euler("xyz", [100.0, -20.0, 35.0], degrees=True).as_matrix()
CENTRE = np.array([[0.4, -3.1, 1.3]])  # the camera centre, world metres
INTR = {"f": [[1145.0, 1143.5]], "c": [[451.2, 447.9]], "k": [[-0.21, 0.18, -0.04]], "p": [[0.0021, -0.0013]]}


def _rotations(rng: np.random.Generator, joints: int) -> np.ndarray:
    return Rotation.random(T_FRAMES * joints, random_state=rng).as_matrix().reshape(T_FRAMES, joints, 3, 3)


def _write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


@pytest.fixture
def root(tmp_path: Path) -> Path:
    rng = np.random.default_rng(3)
    base = tmp_path / "train" / "s03"
    smplx = {k: _rotations(rng, j).tolist() for k, j in [("global_orient", 1), ("body_pose", 21), ("jaw_pose", 1)]}
    smplx |= {k: _rotations(rng, j).tolist() for k, j in [("leye_pose", 1), ("reye_pose", 1)]}
    smplx |= {k: _rotations(rng, 15).tolist() for k in ("left_hand_pose", "right_hand_pose")}
    smplx |= {"transl": rng.normal(size=(T_FRAMES, 3)).tolist(), "betas": [[0.5] * 10] * T_FRAMES}
    smplx["expression"] = np.zeros((T_FRAMES, 10)).tolist()
    _write(base / "smplx" / "squat.json", smplx)
    # Joints spread around a point in front of the camera, wide enough for the lens to matter.
    ahead = CENTRE[0] + 3.5 * R_WORLD[2]
    joints = ahead + rng.uniform(-1.0, 1.0, size=(T_FRAMES, 25, 3))
    _write(base / "joints3d_25" / "squat.json", {"joints3d_25": joints.tolist()})
    cam = {
        "extrinsics": {"R": R_WORLD.tolist(), "T": CENTRE.tolist()},
        "intrinsics_w_distortion": INTR,
        "intrinsics_wo_distortion": {"f": INTR["f"][0], "c": INTR["c"][0]},
    }
    _write(base / "camera_parameters" / "50591643" / "squat.json", cam)
    (base / "videos" / "50591643").mkdir(parents=True)
    write_video(base / "videos" / "50591643" / "squat.mp4", np.zeros((T_FRAMES, 16, 24, 3), np.uint8), fps=50.0)
    return tmp_path


def _joints(root: Path) -> np.ndarray:
    return np.array(json.loads((root / "train/s03/joints3d_25/squat.json").read_text())["joints3d_25"])


def fit3d_project(points_cam: np.ndarray) -> np.ndarray:
    """Fit3D's project_3d_to_2d ('w_distortion'), written out term by term from its formula."""
    (fx, fy), (cx, cy) = INTR["f"][0], INTR["c"][0]
    (k1, k2, k3), (p1, p2) = INTR["k"][0], INTR["p"][0]
    x, y = points_cam[:, 0] / points_cam[:, 2], points_cam[:, 1] / points_cam[:, 2]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    tan = x * p2 + y * p1  # x . p' with p' = (p2, p1)
    u = x * (radial + tan) + r2 * p2
    v = y * (radial + tan) + r2 * p1
    return np.stack([fx * u + cx, fy * v + cy], axis=1)


def test_camera_matches_the_camera_centre_convention(root: Path) -> None:
    seq = read_fit3d(root, "train", "s03", "squat", "50591643")
    X = _joints(root)[1]
    expected = (X - CENTRE) @ R_WORLD.T
    got = X @ seq.cameras.R[1].T + seq.cameras.t[1]
    assert np.abs(got - expected).max() < 1e-12
    assert seq.num_frames == T_FRAMES and seq.fps == 50.0 and seq.split == "train"
    assert seq.image_size == (24, 16)  # read off the video's header
    assert np.array_equal(seq.frames.indices, np.arange(T_FRAMES))  # type: ignore[union-attr]


def test_opencv_projection_reproduces_fit3d_lens(root: Path) -> None:
    seq = read_fit3d(root, "train", "s03", "squat", "50591643")
    cams = seq.cameras
    X = _joints(root).reshape(-1, 3)
    rvec = cv2.Rodrigues(cams.R[0])[0]
    uv, _ = cv2.projectPoints(X, rvec, cams.t[0], cams.K[0], cams.dist[0])  # type: ignore[index]
    reference = fit3d_project((X - CENTRE) @ R_WORLD.T)
    # The lens must matter on this fixture, or the check would pass with no distortion at all.
    pinhole, _ = cv2.projectPoints(X, rvec, cams.t[0], cams.K[0], None)
    assert np.abs(pinhole[:, 0] - reference).max() > 5.0
    assert np.abs(uv[:, 0] - reference).max() < 0.01


def test_the_labels_projection_reproduces_fit3d_lens(root: Path) -> None:
    """camera.project_distorted, which writes dataset_joints_img, takes the record's 12
    coefficients as OpenCV does: Fit3D's own formula to within 0.01 px."""
    from blanketgen.camera import Intrinsics, project_distorted

    seq = read_fit3d(root, "train", "s03", "squat", "50591643")
    K = seq.cameras.K[0]
    intr = Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], 900, 900)
    X = _joints(root).reshape(-1, 3)
    got = project_distorted(X @ seq.cameras.R[0].T + seq.cameras.t[0], intr, seq.cameras.dist[0])  # type: ignore[index]
    assert np.abs(got - fit3d_project((X - CENTRE) @ R_WORLD.T)).max() < 0.01


def test_poses_are_the_rotation_matrices_as_axis_angle(root: Path) -> None:
    seq = read_fit3d(root, "train", "s03", "squat", "50591643")
    data = json.loads((root / "train/s03/smplx/squat.json").read_text())
    poses = seq.subjects[0].poses.reshape(T_FRAMES, 55, 3)
    blocks = [("global_orient", 0, 1), ("body_pose", 1, 22), ("jaw_pose", 22, 23), ("leye_pose", 23, 24)]
    blocks += [("reye_pose", 24, 25), ("left_hand_pose", 25, 40), ("right_hand_pose", 40, 55)]
    for key, lo, hi in blocks:
        back = Rotation.from_rotvec(poses[:, lo:hi].reshape(-1, 3)).as_matrix()
        assert np.abs(back - np.array(data[key]).reshape(-1, 3, 3)).max() < 1e-9, key
    assert seq.subjects[0].model == "smplx" and np.allclose(seq.subjects[0].trans, data["transl"])
    assert seq.subjects[0].joints_world.shape == (T_FRAMES, 25, 3)  # type: ignore[union-attr]


def test_missing_key_is_one_line_naming_the_file(root: Path) -> None:
    cam_json = root / "train/s03/camera_parameters/50591643/squat.json"
    cam = json.loads(cam_json.read_text())
    del cam["intrinsics_w_distortion"]["p"]
    cam_json.write_text(json.dumps(cam))
    with pytest.raises(DatasetError) as err:
        read_fit3d(root, "train", "s03", "squat", "50591643")
    message = str(err.value)
    assert "\n" not in message and str(cam_json) in message and "'intrinsics_w_distortion.p'" in message


def test_bad_shape_and_missing_file_name_the_file(root: Path) -> None:
    with pytest.raises(DatasetError, match=r"camera_parameters/60457274/squat\.json: file not found"):
        read_fit3d(root, "train", "s03", "squat", "60457274")
    smplx_json = root / "train/s03/smplx/squat.json"
    data = json.loads(smplx_json.read_text())
    data["body_pose"] = data["body_pose"][:2]
    smplx_json.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=r"squat\.json: key 'body_pose' must have shape \(4, 21, 3, 3\)"):
        read_fit3d(root, "train", "s03", "squat", "50591643")


def test_list_fit3d_filters(root: Path) -> None:
    assert list(list_fit3d(root)) == [("train", "s03", "squat", "50591643")]
    assert list(list_fit3d(root, subjects=["s04"])) == []
    assert list(list_fit3d(root, actions=["squat"], cameras=["50591643"])) == [("train", "s03", "squat", "50591643")]


def test_smplx_poses_as_smpls_keep_the_body_joints_and_still_the_hands() -> None:
    from blanketgen.body.smplx_model import smpl_part_weights, smpl_pose

    poses = np.random.default_rng(0).normal(size=(3, 165))
    smpl = smpl_pose(poses)
    assert smpl.shape == (3, 72) and np.array_equal(smpl[:, :66], poses[:, :66]) and not smpl[:, 66:].any()
    w = np.zeros((2, 55))
    w[0, 22], w[0, 30], w[1, 45], w[1, 3] = 0.5, 0.5, 0.75, 0.25  # jaw + a left finger; a right finger + spine
    parts = smpl_part_weights(w)
    assert parts[0, 15] == 0.5 and parts[0, 22] == 0.5 and parts[1, 23] == 0.75 and parts[1, 3] == 0.25


def test_the_pelvis_is_placed_from_the_hips(root: Path) -> None:
    """SMPL's pelvis sits 9 cm up the spine from the hips' midpoint (SMPL's neutral rest), turned
    with the body."""
    from blanketgen.body.skeleton import SMPL_NEUTRAL_REST
    from blanketgen.datasets.fit3d import smpl_pelvis

    joints = np.zeros((2, 25, 3))
    joints[:, 1], joints[:, 4] = [0.1, 0.0, 1.0], [-0.1, 0.0, 1.0]
    orient = np.array([[0.0, 0.0, 0.0], [np.pi / 2, 0.0, 0.0]])  # the second turned Y-up to Z-up
    up = SMPL_NEUTRAL_REST[0, 1] - SMPL_NEUTRAL_REST[1, 1]
    pelvis = smpl_pelvis(joints, orient)
    assert abs(pelvis[0, 1] - up) < 1e-9 and abs(pelvis[1, 2] - (1.0 + up)) < 1e-9 and 0.08 < up < 0.1


def test_augment_fit3d_usage_errors_are_one_line(tmp_path: Path, root: Path, capsys) -> None:
    from blanketgen.cli import main

    out = str(tmp_path / "out")
    assert main(["augment", "--dataset", "fit3d", "--out", out]) == 2
    assert "--dataset fit3d reads --root ROOT" in capsys.readouterr().err
    assert main(["augment", "--dataset", "fit3d", "--root", str(root), "--subjects", "s99", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "no Fit3D recording" in err and "--subjects s99" in err and err.count("\n") == 1
    assert main(["augment", "--pw3d-root", str(root), "--cameras", "50591643", "--out", out]) == 2
    assert "are for --dataset fit3d" in capsys.readouterr().err


def test_augment_fit3d_refuses_the_smpl_body_naming_the_file(tmp_path: Path, root: Path, capsys) -> None:
    from blanketgen.cli import main

    from conftest import write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    args = ["augment", "--dataset", "fit3d", "--root", str(root), "--out", str(tmp_path / "out")]
    assert main([*args, "--body-model", "smpl", "--smpl-dir", str(tmp_path / "smpl"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "smplx/squat.json: subject 0 is a smplx body; --body-model smpl poses smpl parameters only" in err


def test_group_path_names_a_subject_action_and_its_cameras(root: Path) -> None:
    from blanketgen.datasets.fit3d import group_of, group_path, recording_files

    path = group_path(root, "train", "s03", "squat", ["50591643", "58860488"])
    assert group_of(path) == (root, "train", "s03", "squat", ("50591643", "58860488"))
    assert group_of(root / "train/s03/smplx/squat.json") is None  # no cameras: not a group
    files = recording_files(path)
    assert root / "train/s03/camera_parameters/58860488/squat.json" in files and len(files) == 4


def test_the_bed_is_placed_from_the_camera_that_sees_the_front() -> None:
    """A body facing -Y: of a camera on -Y 40 degrees off to the side, one square on the
    side (+X) and one behind, the first sees the front."""
    from blanketgen.camera import Intrinsics
    from blanketgen.runner.views import CameraTrack, View, front_view

    def view(centre: list[float]) -> View:
        E = np.eye(4)
        E[:3, 3] = -np.asarray(centre)  # the rotation does not matter: only the centre is read
        track = CameraTrack(E[None], np.ones(1, bool), np.zeros(1, bool))
        return View(None, Intrinsics(1, 1, 0, 0, 1, 1), None, [track])  # type: ignore[arg-type]

    views = [view([3.0, 0.0, 1.0]), view([0.0, 3.0, 1.0]), view([-2.0, -2.5, 1.0])]
    forward = np.array([0.0, -1.0, 0.0])
    assert front_view(views, 0, 0, np.array([0.0, 0.0, 1.0]), forward) == 2
    assert front_view(views[:1], 0, 0, np.zeros(3), forward) == 0
