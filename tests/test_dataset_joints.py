"""The dataset's own joints in both jsons, checked against the fixture pickle projected here."""

import json
import pickle

import numpy as np
from pycocotools.coco import COCO

from blanketgen.camera import Intrinsics, project_distorted
from blanketgen.runner.augment import Augmenter


class AtRest:
    """A simulator that keeps the blanket where it was laid."""

    def simulate(self, job, on_frame=None):
        rest = job.blankets[0].rest_vertices.astype(np.float32)
        for i in range(job.frames):
            if on_frame is not None and not on_frame(i, rest.copy()[None]):
                break


class Blank:
    def render(self, job, frames):
        for _ in frames:
            yield np.zeros((job.intrinsics.height, job.intrinsics.width, 4), np.float32)


def test_both_jsons_carry_the_pickles_joints_projected_with_its_own_camera_at_the_output_size(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import toy_smpl_config, write_fixture, write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    pkl = write_fixture(tmp_path / "pw3d", n_frames=3, size=(48, 64))
    data = pickle.loads(pkl.read_bytes(), encoding="latin1")
    # Joints a few millimetres off the poses' own: the keys must hold these, not the body model's.
    data["jointPositions"][0] = data["jointPositions"][0] + np.random.default_rng(1).normal(0, 0.005, (3, 72))
    pkl.write_bytes(pickle.dumps(data, protocol=2))
    cfg = toy_smpl_config(tmp_path / "smpl", **{"output.size": (96, 128)})  # twice the fixture's: pixels scale
    out = tmp_path / "out"
    Augmenter(cfg, body=SmplBody(tmp_path / "smpl"), simulator=AtRest(), renderer=Blank()).run(
        tmp_path / "pw3d", out, ("train",)
    )
    joints = np.asarray(data["jointPositions"][0], dtype=np.float64).reshape(-1, 24, 3)
    cams, K = np.asarray(data["cam_poses"]), np.asarray(data["cam_intrinsics"], dtype=np.float64)
    s = 2.0  # 48 x 64 -> 96 x 128, about the pixel edges (OpenCV's first pixel centre at 0)
    fx, fy, cx, cy = K[0, 0] * s, K[1, 1] * s, (K[0, 2] + 0.5) * s - 0.5, (K[1, 2] + 0.5) * s - 0.5

    hybrik = json.loads((out / "json" / "3DPW_train.json").read_text())
    coco = COCO(str(out / "json" / "coco_keypoints_train.json"))  # pycocotools reads the extra keys
    frames = {im["id"]: im["source_frame"] for im in hybrik["images"]}
    assert len(hybrik["annotations"]) == 3 and len(coco.getAnnIds()) == 3
    for a in hybrik["annotations"] + coco.loadAnns(coco.getAnnIds()):
        f = frames[a["image_id"]]
        X = joints[f] @ cams[f, :3, :3].T + cams[f, :3, 3]
        uv = np.stack([fx * X[:, 0] / X[:, 2] + cx, fy * X[:, 1] / X[:, 2] + cy], axis=1)
        cam, img = np.asarray(a["dataset_joints_cam"]), np.asarray(a["dataset_joints_img"])
        assert cam.shape == (24, 3) and img.shape == (24, 2)
        assert np.abs(cam - X).max() < 1e-6
        assert np.abs(img - uv).max() < 1.0
        if "smpl_joint_cam" in a:  # the body model's joints are not the pickle's
            assert np.abs(np.asarray(a["smpl_joint_cam"]) - X).max() > 2e-3


def test_the_lens_distortion_is_opencvs():
    # Values from cv2.projectPoints(P, 0, 0, K, dist) with dist = (k1, k2, p1, p2, k3).
    K = Intrinsics(500.0, 480.0, 320.0, 240.0, 640, 480)
    P = np.array([[0.5, 0.2, 1.0], [-0.9, 0.6, 2.0]])
    uv = project_distorted(P, K, np.array([0.1, 0.01, 0.001, 0.002, 0.0005]))
    np.testing.assert_allclose(uv, [[578.35329862, 339.23550667], [88.7859331, 388.30460281]], atol=1e-6)
    np.testing.assert_allclose(project_distorted(P, K, None), [[570.0, 336.0], [95.0, 384.0]])
