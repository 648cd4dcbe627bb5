"""Fit3D, read into the sequence record: one subject, one action, one of four cameras.

Layout (docs/datasets/fit3d.md): ``ROOT/<subset>/<subject>/videos/<camera>/<action>.mp4``,
``camera_parameters/<camera>/<action>.json``, ``smplx/<action>.json`` and
``joints3d_25/<action>.json``. Cameras come as rotation R and camera centre T
(x_cam = (x - T) R^T) with Human3.6M's lens model; SMPL-X poses as rotation matrices.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.body.skeleton import SMPL_NEUTRAL_REST
from blanketgen.datasets.sequence import Cameras, Sequence, Subject, VideoFile
from blanketgen.datasets.validate import DatasetError, validate_sequence
from blanketgen.video import VideoError, VideoReader

CAMERAS = ("50591643", "58860488", "60457274", "65906101")
FPS = 50.0
IMAGE_SIZE = (900, 900)
HIPS = (1, 4)  # joints3d_25's right and left hip (Human3.6M's order)
# SMPL-X's pose blocks in the order of its full pose (axis-angle 55 x 3 = 165 values).
POSE_BLOCKS = (
    ("global_orient", 1),
    ("body_pose", 21),
    ("jaw_pose", 1),
    ("leye_pose", 1),
    ("reye_pose", 1),
    ("left_hand_pose", 15),
    ("right_hand_pose", 15),
)


def _load(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DatasetError(f"{path}: not a readable json file ({type(err).__name__}: {err})") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected an object at the top level, got {type(data).__name__}")
    return data


def _get(data: dict, path: Path, key: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """``data[key]`` (dots go into nested objects) as a finite float array of ``shape``
    (None: any length)."""
    value: object = data
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            raise DatasetError(f"{path}: missing key '{key}'")
        value = value[part]
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DatasetError(f"{path}: key '{key}' is not an array of numbers") from None
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape, strict=True)):
        want = ", ".join("T" if s is None else str(s) for s in shape)
        raise DatasetError(f"{path}: key '{key}' must have shape ({want}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise DatasetError(f"{path}: key '{key}' holds NaN or infinite values")
    return arr


def opencv_distortion(k: np.ndarray, p: np.ndarray) -> np.ndarray:
    """OpenCV's 12 coefficients (k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4) that reproduce Fit3D's
    (Human3.6M's) lens exactly: its tangential term is half OpenCV's plus a thin-prism r^2
    term (the derivation is on docs/datasets/fit3d.md)."""
    (k1, k2, k3), (p1, p2) = k, p
    return np.array([k1, k2, p1 / 2, p2 / 2, k3, 0.0, 0.0, 0.0, p2 / 2, 0.0, p1 / 2, 0.0])


def read_cameras(path: Path, n: int) -> Cameras:
    """The camera json as ``n`` frames of one OpenCV camera: R_cv = R, t = -R T."""
    data = _load(path)
    R = _get(data, path, "extrinsics.R", (3, 3))
    T = _get(data, path, "extrinsics.T", (1, 3))[0]
    f = _get(data, path, "intrinsics_w_distortion.f", (1, 2))[0]
    c = _get(data, path, "intrinsics_w_distortion.c", (1, 2))[0]
    k = _get(data, path, "intrinsics_w_distortion.k", (1, 3))[0]
    p = _get(data, path, "intrinsics_w_distortion.p", (1, 2))[0]
    K = np.array([[f[0], 0.0, c[0]], [0.0, f[1], c[1]], [0.0, 0.0, 1.0]])
    return Cameras(K=_tile(K, n), R=_tile(R, n), t=_tile(-R @ T, n), dist=_tile(opencv_distortion(k, p), n))


def _tile(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` on each of ``n`` frames (Fit3D's cameras are static through an action)."""
    return np.repeat(a[None], n, axis=0)


def read_smplx(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """poses (T, 165) axis-angle, trans (T, 3) metres and betas (10,) of the smplx json."""
    data = _load(path)
    blocks = []
    n: int | None = None
    for key, joints in POSE_BLOCKS:
        mats = _get(data, path, key, (n, joints, 3, 3))
        n = len(mats)
        det = np.linalg.det(mats)
        if np.abs(mats @ mats.swapaxes(-1, -2) - np.eye(3)).max(initial=0.0) > 1e-3 or (det < 0).any():
            raise DatasetError(f"{path}: key '{key}' holds a matrix that is not a rotation")
        blocks.append(Rotation.from_matrix(mats.reshape(-1, 3, 3)).as_rotvec().reshape(n, joints * 3))
    trans = _get(data, path, "transl", (n, 3))
    betas = _get(data, path, "betas", (n, 10))
    if n == 0:
        raise DatasetError(f"{path}: key 'global_orient' has no frames")
    return np.concatenate(blocks, axis=1), trans, betas.mean(axis=0)


def smpl_pelvis(joints: np.ndarray, global_orient: np.ndarray) -> np.ndarray:
    """(T, 3) SMPL's pelvis joint (its root, where the body turns) placed from the dataset's
    hips: their midpoint plus SMPL's neutral offset from the hips' midpoint to the pelvis,
    turned by the body's global orientation (T, 3 axis-angle). The body's root without
    SMPL-X's model files, whose rest pelvis depends on the betas."""
    rest = SMPL_NEUTRAL_REST[0] - SMPL_NEUTRAL_REST[[1, 2]].mean(axis=0)
    mid = np.asarray(joints)[:, list(HIPS)].mean(axis=1)
    return mid + Rotation.from_rotvec(np.asarray(global_orient)).apply(rest)


def fit3d_paths(root: Path | str, subset: str, subject: str, action: str, camera: str) -> dict[str, Path]:
    """The four files of one recording, by what they hold."""
    base = Path(root) / subset / subject
    return {
        "video": base / "videos" / camera / f"{action}.mp4",
        "camera": base / "camera_parameters" / camera / f"{action}.json",
        "smplx": base / "smplx" / f"{action}.json",
        "joints": base / "joints3d_25" / f"{action}.json",
    }


def read_fit3d(root: Path | str, subset: str, subject: str, action: str, camera: str) -> Sequence:
    """One Fit3D recording as a sequence record: a neutral SMPL-X body in world metres, the
    static camera on every frame, the video's frames 0..T-1 (not decoded here; its size read
    off its header, 900 x 900 in Fit3D) at 50 fps."""
    paths = fit3d_paths(root, subset, subject, action, camera)
    poses, trans, betas = read_smplx(paths["smplx"])
    n = len(poses)
    joints = _get(_load(paths["joints"]), paths["joints"], "joints3d_25", (None, 25, 3))
    if len(joints) != n:
        raise DatasetError(f"{paths['joints']}: key 'joints3d_25' has {len(joints)} frames, {paths['smplx']} has {n}")
    cameras = read_cameras(paths["camera"], n)
    if not paths["video"].is_file():
        raise DatasetError(f"{paths['video']}: video not found")
    try:
        with VideoReader(paths["video"]) as video:
            size = video.size
    except VideoError as err:
        raise DatasetError(str(err)) from None
    body = Subject(
        model="smplx",
        betas=betas,
        gender="n",
        poses=poses,
        trans=trans,
        valid=np.ones(n, bool),
        joints_world=joints,
        root_world=smpl_pelvis(joints, poses[:, :3]),
    )
    seq = Sequence(
        name=f"{subject}_{action}_{camera}",
        split=subset,
        path=paths["smplx"],
        fps=FPS,
        subjects=(body,),
        cameras=cameras,
        frames=VideoFile(paths["video"], np.arange(n)),
        image_size=size,
    )
    return validate_sequence(seq)


def recording_of(camera_json: Path | str) -> tuple[Path, str, str, str, str] | None:
    """(root, subset, subject, action, camera) of a recording named by its camera json
    (``ROOT/<subset>/<subject>/camera_parameters/<camera>/<action>.json``), or None for a path
    not in that layout: the runner names a Fit3D recording by that file."""
    p = Path(camera_json)
    if p.suffix != ".json" or len(p.parents) < 5 or p.parents[1].name != "camera_parameters":
        return None
    return p.parents[4], p.parents[3].name, p.parents[2].name, p.stem, p.parent.name


def group_path(root: Path | str, subset: str, subject: str, action: str, cameras: Iterable[str]) -> Path:
    """The name the runner gives one subject-action seen by several cameras, simulated once:
    its SMPL-X json, the cameras after a ``#`` (``.../smplx/squat.json#50591643,58860488``)."""
    return Path(f"{fit3d_paths(root, subset, subject, action, '')['smplx']}#{','.join(cameras)}")


def group_of(path: Path | str) -> tuple[Path, str, str, str, tuple[str, ...]] | None:
    """(root, subset, subject, action, cameras) of a ``group_path``, or None."""
    text = str(path)
    if "#" not in text:
        return None
    json_path, cameras = text.rsplit("#", 1)
    p = Path(json_path)
    if p.suffix != ".json" or len(p.parents) < 4 or p.parent.name != "smplx" or not cameras:
        return None
    return p.parents[3], p.parents[2].name, p.parents[1].name, p.stem, tuple(cameras.split(","))


def recording_files(path: Path | str) -> list[Path]:
    """The json files a recording (a camera json) or a group (``group_path``) is read from:
    what a change of the input is told by (the videos are not hashed)."""
    group = group_of(path)
    if group is not None:
        root, subset, subject, action, cameras = group
        views = [fit3d_paths(root, subset, subject, action, c) for c in cameras]
        return [v["camera"] for v in views] + [views[0]["smplx"], views[0]["joints"]]
    where = recording_of(path)
    assert where is not None, path
    paths = fit3d_paths(*where)
    return [paths["camera"], paths["smplx"], paths["joints"]]


def read_views(path: Path | str) -> list[Sequence]:
    """A group's recordings (``group_path``), one per camera, in its order."""
    group = group_of(path)
    if group is None:
        raise DatasetError(f"{path}: not a Fit3D subject-action with its cameras (.../smplx/<action>.json#CAMERAS)")
    root, subset, subject, action, cameras = group
    return [read_fit3d(root, subset, subject, action, c) for c in cameras]


def read_recording(camera_json: Path | str) -> Sequence:
    """The recording whose camera json is ``camera_json`` (``recording_of``), or a group's
    first camera's (``group_path``)."""
    if group_of(camera_json) is not None:
        return read_views(camera_json)[0]
    where = recording_of(camera_json)
    if where is None:
        raise DatasetError(f"{camera_json}: not a Fit3D camera json (ROOT/<subset>/<subject>/camera_parameters/...)")
    return read_fit3d(*where)


def list_fit3d(
    root: Path | str,
    subjects: Iterable[str] | None = None,
    actions: Iterable[str] | None = None,
    cameras: Iterable[str] | None = None,
) -> Iterator[tuple[str, str, str, str]]:
    """(subset, subject, action, camera) of every recording under ``root`` with a camera json,
    in sorted order; None keeps all of that kind."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a Fit3D root (no such folder)")
    wanted = [None if v is None else set(v) for v in (subjects, actions, cameras)]
    for cam_json in sorted(root.glob("*/*/camera_parameters/*/*.json")):
        subset, subject = cam_json.parents[3].name, cam_json.parents[2].name
        found = (subject, cam_json.stem, cam_json.parent.name)
        if all(w is None or v in w for w, v in zip(wanted, found, strict=True)):
            yield subset, subject, found[1], found[2]
