"""Fixtures the tests build themselves: 3DPW-format sequences and a small SMPL-format model."""

from __future__ import annotations

import hashlib
import json
import pickle
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from blanketgen.body.joints import OPENPOSE18_FROM_SMPL, SMPL_PARENTS

# A T-pose skeleton in SMPL's rest frame (Y up, facing +Z), metres.
TPOSE = np.array([
    [0.0, -0.24, 0.03], [0.07, -0.33, 0.02], [-0.07, -0.33, 0.02], [0.0, -0.13, 0.0], [0.11, -0.71, 0.02],
    [-0.11, -0.71, 0.02], [0.0, 0.0, 0.03], [0.07, -1.11, -0.02], [-0.07, -1.11, -0.02], [0.0, 0.05, 0.03],
    [0.12, -1.17, 0.1], [-0.12, -1.17, 0.1], [0.0, 0.27, 0.0], [0.08, 0.18, 0.0], [-0.08, 0.18, 0.0],
    [0.0, 0.34, 0.05], [0.18, 0.21, -0.01], [-0.18, 0.21, -0.01], [0.44, 0.19, -0.03], [-0.44, 0.19, -0.03],
    [0.7, 0.2, -0.01], [-0.7, 0.2, -0.01], [0.78, 0.19, -0.01], [-0.78, 0.19, -0.01],
])


def write_toy_smpl(folder: Path, name: str = "SMPL_NEUTRAL.pkl", official: bool = False) -> Path:
    """A real SMPL-format model file: an octahedron per joint.

    Each joint's 6 vertices are skinned to it alone and the joint regressor averages them,
    so posed joints follow SMPL's kinematics exactly; shape blend shapes scale the body.
    ``official``: in the layout of the downloaded files (a Python 2 pickle, arrays as
    chumpy objects, the regressors scipy sparse, the extra keys those files carry);
    otherwise plain numpy arrays in a Python 3 pickle.
    """
    folder.mkdir(parents=True, exist_ok=True)
    offs = 0.03 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    tri = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    v = (TPOSE[:, None] + offs[None]).reshape(-1, 3)
    # smplx reads face keypoints at SMPL's vertex ids, so the file has SMPL's 6890 vertices;
    # those past the octahedra sit at the pelvis, skinned to it, in no face.
    v = np.concatenate([v, np.repeat(TPOSE[:1], 6890 - len(v), axis=0)])
    V = len(v)
    faces = np.concatenate([tri + 6 * j for j in range(24)])
    weights = np.zeros((V, 24))
    weights[np.arange(144), np.arange(144) // 6] = 1.0
    weights[144:, 0] = 1.0
    J_reg = weights.T.copy()
    J_reg[:, 144:] = 0.0
    J_reg /= 6.0
    shapedirs = np.zeros((V, 3, 10))
    shapedirs[:, :, 0] = 0.05 * (v - v.mean(0))  # beta 0 makes the body bigger
    kintree = np.array([[4294967295] + list(SMPL_PARENTS[1:]), list(range(24))], dtype=np.int64)
    model = {"v_template": v, "shapedirs": shapedirs, "posedirs": np.zeros((V, 3, 207)), "J_regressor": J_reg,
             "weights": weights, "kintree_table": kintree, "f": faces.astype(np.int64)}
    path = folder / name
    if official:
        from py2pickle import Ch, CscMatrix, dumps_py2

        model = {"J_regressor_prior": CscMatrix(J_reg), "f": model["f"].astype(np.uint32), "J_regressor": CscMatrix(J_reg),
                 "kintree_table": kintree, "J": Ch(TPOSE.copy()), "weights_prior": Ch(weights), "weights": Ch(weights),
                 "vert_sym_idxs": np.arange(V), "posedirs": Ch(model["posedirs"]), "pose_training_info": {"numhidden": 0},
                 "bs_style": "lbs", "v_template": Ch(v), "shapedirs": Ch(shapedirs), "bs_type": "lrotmin"}
        path.write_bytes(dumps_py2(model))
        return path
    with open(path, "wb") as fh:
        pickle.dump(model, fh)
    return path


# OpenPose's scatter around the SMPL joints in the fixtures, in pixels of a 1920 px image.
DETECTION_NOISE_PX_AT_1920 = 8.0


def smpl_fk(poses: np.ndarray, trans: np.ndarray, rest: np.ndarray = TPOSE) -> np.ndarray:
    """(N, 72) axis-angle poses, (N, 3) trans -> (N, 24, 3) joints: SMPL's forward kinematics
    on the rest skeleton ``rest`` (the root rotates about its own rest position, then
    ``trans`` is added), written here independently of blanketgen's body code."""
    n = len(poses)
    R = Rotation.from_rotvec(np.asarray(poses, dtype=np.float64).reshape(-1, 3)).as_matrix().reshape(n, 24, 3, 3)
    G = np.zeros((n, 24, 3, 3))
    out = np.zeros((n, 24, 3))
    for j in range(24):
        p = SMPL_PARENTS[j]
        if p < 0:
            G[:, j], out[:, j] = R[:, j], rest[j]
        else:
            G[:, j] = G[:, p] @ R[:, j]
            out[:, j] = out[:, p] + np.einsum("nij,j->ni", G[:, p], rest[j] - rest[p])
    return out + np.asarray(trans)[:, None]


def realistic_poses2d(uv: np.ndarray, rng: np.random.Generator, noise_px: float, miss: float = 0.1) -> np.ndarray:
    """(N, 24, 2) projected SMPL joints -> (N, 3, 18) as 3DPW stores OpenPose detections:
    COCO-18 order (x, y, confidence), a few pixels of noise, some joints missed (all zero)
    and some detected with low confidence."""
    n = len(uv)
    op = np.zeros((n, 3, 18))
    for k, j in enumerate(OPENPOSE18_FROM_SMPL):
        if j >= 0:
            op[:, :2, k] = uv[:, j] + rng.normal(0, noise_px, (n, 2))
            op[:, 2, k] = rng.uniform(0.4, 0.95, n)
    missed = rng.uniform(size=(n, 18)) < miss
    op[:, :, :][np.repeat(missed[:, None], 3, axis=1)] = 0.0
    low = (rng.uniform(size=(n, 18)) < miss) & ~missed
    op[:, 2][low] = 0.05
    return op


def opencv_project(points_world: np.ndarray, K: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Independent of blanketgen.camera: homogeneous K [R|t] X."""
    X = np.concatenate([points_world, np.ones(points_world.shape[:-1] + (1,))], axis=-1)
    x = X @ (K @ E[:3]).T
    return x[..., :2] / x[..., 2:3]


def write_fixture(root: Path, n_frames: int = 6, size=(64, 96), subjects: int = 1, valid=None, name: str = "fixture_seq",
                  split: str = "train", limb_flick: float = 0.0, spacing: float = 1.8, focal: float = 80.0,
                  swing: float = 0.0, pan_deg: float = 5.0, walk_m: float = 0.1, cam_x0: float = 0.0) -> Path:
    """A 3DPW-format sequence: walking-camera extrinsics, joints in front of it, gray frames.

    With ``limb_flick`` (radians) it also has 60 Hz poses in which the left knee flicks by
    that angle on every in-between sample, a motion the 30 Hz poses do not show at all.
    ``focal`` is in pixels (80 frames the people small in the tests' 64 x 96 images).
    With ``swing`` (radians) the subjects stand in a T-pose and walk on the spot: the hips
    swing by that much in antiphase at 1 Hz, the knees bend on the forward swing, the
    elbows flex and extend (the standing scene of issue 11's yield item). The camera turns
    by ``pan_deg`` and steps sideways by ``walk_m`` per frame from ``cam_x0`` (the x of its
    world-to-camera translation).
    """
    rng = np.random.default_rng(0)
    W, H = size
    K = np.array([[focal, 0, W / 2 - 0.3], [0, focal, H / 2 + 0.7], [0, 0, 1]])
    cams = []
    for i in range(n_frames):
        R = Rotation.from_euler("y", pan_deg * i, degrees=True).as_matrix() @ np.diag([1, -1, -1])
        E = np.eye(4)
        E[:3, :3] = R
        E[:3, 3] = [cam_x0 + walk_m * i, 0.9, 3.0]
        cams.append(E)
    cams = np.stack(cams)
    poses, trans, joints, p2d = [], [], [], []
    for s in range(subjects):
        t = np.stack([[spacing * s + 0.02 * i, 0.24, 0.01 * i] for i in range(n_frames)])  # side by side
        # A still pose (small random joint angles, upright) with a slow left knee and elbow.
        pose = np.tile(rng.normal(0, 0.05, 72), (n_frames, 1))
        pose[:, :3] = 0.0
        pose[:, 4 * 3] += 0.02 * np.arange(n_frames)
        pose[:, 18 * 3 + 1] -= 0.02 * np.arange(n_frames)
        if swing:
            phase = 2 * np.pi * np.arange(n_frames) / 30.0 + np.pi * s
            pose[:, 16 * 3:18 * 3] = 0.0  # T-pose arms
            pose[:, 1 * 3], pose[:, 2 * 3] = -swing * np.sin(phase), swing * np.sin(phase)  # hips, antiphase
            pose[:, 4 * 3] = swing * np.clip(np.sin(phase), 0, None) * 1.5  # knee bends as its leg swings forward
            pose[:, 5 * 3] = swing * np.clip(-np.sin(phase), 0, None) * 1.5
            pose[:, 18 * 3 + 1] = -0.5 * swing * (1 - np.cos(phase))  # elbows
            pose[:, 19 * 3 + 1] = 0.5 * swing * (1 - np.cos(phase))
        jp = smpl_fk(pose, t)  # what 3DPW's jointPositions are: SMPL's joints of the poses
        uv = np.stack([opencv_project(jp[i], K, cams[i]) for i in range(n_frames)])
        op = realistic_poses2d(uv, rng, noise_px=DETECTION_NOISE_PX_AT_1920 * max(W, H) / 1920)
        poses.append(pose)
        trans.append(t)
        joints.append(jp.reshape(n_frames, 72))
        p2d.append(op)
    extra = {}
    if limb_flick:
        p60 = np.repeat(np.stack(poses), 2, axis=1)  # (S, 2N, 72), samples 2i are the images'
        p60[:, 1::2, 4 * 3] = limb_flick
        t60 = np.repeat(np.stack(trans), 2, axis=1)
        extra = {"poses_60Hz": list(p60), "trans_60Hz": list(t60), "img_frame_ids": 2 * np.arange(n_frames)}
    seq = {"sequence": name, "betas": [np.zeros(300) for _ in range(subjects)], "poses": poses, "trans": trans,
           "genders": ["m"] * subjects, "jointPositions": joints, "poses2d": p2d, "cam_poses": cams,
           "campose_valid": [np.ones(n_frames, bool) if valid is None else np.asarray(valid, bool) for _ in range(subjects)],
           "cam_intrinsics": K, "img_frame_ids": np.arange(n_frames), **extra}
    (root / "sequenceFiles" / split).mkdir(parents=True, exist_ok=True)
    path = root / "sequenceFiles" / split / f"{name}.pkl"
    from py2pickle import dumps_py2

    path.write_bytes(dumps_py2(seq))  # as 3DPW's files are: Python 2 pickles
    img_dir = root / "imageFiles" / name
    img_dir.mkdir(parents=True, exist_ok=True)
    for i in range(n_frames):
        Image.fromarray(np.full((H, W, 3), 100 + i, np.uint8)).save(img_dir / f"image_{i:05d}.jpg")
    return path


@pytest.fixture
def fixture_root(tmp_path: Path) -> Path:
    root = tmp_path / "pw3d"
    write_fixture(root)
    return root


@pytest.fixture(scope="session")
def demo_out(tmp_path_factory):
    """``blanketgen demo`` at its smallest (Cycles, 3 frames, 90x160, 2 samples), with its
    BlazePose baseline and HTML report; shared by every test that reads a real output."""
    from blanketgen.cli import main

    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--frames", "3", "--size", "90x160", "--samples", "2", "--quiet"]) == 0
    return out


@pytest.fixture(scope="session")
def anny_body():
    from blanketgen.body.anny_model import AnnyBody

    return AnnyBody()


def snapshot(out: Path) -> dict:
    """Everything a user reads of an augmented root: every image by hash, the jsons,
    segments.json (less the input path) and report.json."""
    files = {str(p.relative_to(out)): hashlib.md5(p.read_bytes()).hexdigest()
             for p in sorted((out / "imageFiles").rglob("*")) if p.is_file()}
    jsons = {p.name: json.loads(p.read_text()) for p in sorted((out / "json").glob("*.json"))}
    seg = json.loads((out / "segments.json").read_text())
    seg.pop("pw3d_root")
    return {"files": files, "json": jsons, "segments": seg, "report": json.loads((out / "report.json").read_text())}


def jsons_point_at_existing_images(out: Path) -> None:
    for split_json in (out / "json").glob("3DPW_*.json"):
        for im in json.loads(split_json.read_text())["images"]:
            assert (out / "imageFiles" / im["sequence"] / im["file_name"]).exists()
