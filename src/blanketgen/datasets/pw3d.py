"""3DPW sequence files: read them safely as the sequence record (datasets.sequence), write
files of the same structure.

Layout: ``ROOT/sequenceFiles/<split>/<seq>.pkl`` and ``ROOT/imageFiles/<seq>/image_%05d.jpg``,
images numbered by the 30 Hz frame index. Pickle keys are the ones the files really have
(``genders``, ``poses2d``), not the readme's spelling. ``betas`` may hold 300 values; the
first 10 are SMPL's.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.atomic import atomic_file
from blanketgen.datasets.safe_pickle import UnsafePickleError, safe_load
from blanketgen.datasets.scene_spec import SceneSpec, parse_scene
from blanketgen.datasets.sequence import Cameras, ImageFiles, Sequence, Subject
from blanketgen.datasets.validate import DatasetError, check_fps, check_name, validate_sequence

SPLITS = ("train", "validation", "test")
IMAGE_NAME = "image_{:05d}.jpg"


# Everything PIL raises on a bad file: truncated or corrupt (OSError, SyntaxError, ValueError)
# and a header claiming more pixels than PIL agrees to decode (DecompressionBombError).
IMAGE_ERRORS: tuple[type[Exception], ...] = (OSError, SyntaxError, ValueError, Image.DecompressionBombError)
FPS = 30.0  # 3DPW's images and poses (its IMU poses are 60 Hz: poses_60Hz)
# The pickle's names for the record's fields (datasets.validate.RECORD_FIELDS).
FIELDS = {
    "name": "sequence",
    "frames": "imageFiles",
    "frame_60hz": "img_frame_ids",
    "K": "cam_intrinsics",
    "R": "cam_poses",
    "t": "cam_poses",
    "gender": "genders",
    "valid": "campose_valid",
    "joints_world": "jointPositions",
    "poses_60hz": "poses_60Hz",
    "trans_60hz": "trans_60Hz",
}


def _array(data: dict, key: str, path: Path, subject: int | None = None) -> np.ndarray:
    """The field as a float array; its shape and values are checked on the record
    (datasets.validate)."""
    where = f"{path}: field '{key}'" + (f" (subject {subject})" if subject is not None else "")
    try:
        value = data[key] if subject is None else data[key][subject]
    except (TypeError, IndexError, KeyError):
        raise DatasetError(f"{where}: missing, or not a list with one entry per subject") from None
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DatasetError(f"{where} is not numeric: {err}") from None


def _read_60hz(data: dict, path: Path, n_subj: int) -> tuple[list | None, list | None, np.ndarray | None]:
    """3DPW's IMU-rate poses and the 60 Hz sample each image was taken at."""
    frame_ids = None
    if data.get("img_frame_ids") is not None:
        try:
            frame_ids = np.asarray(data["img_frame_ids"], dtype=np.float64)
        except (TypeError, ValueError):
            raise DatasetError(f"{path}: field 'img_frame_ids' is not a list of frame numbers") from None
        if np.isfinite(frame_ids).all() and (frame_ids == np.round(frame_ids)).all():
            frame_ids = frame_ids.astype(np.int64)  # whole numbers, as the record holds them
    p60 = [_array(data, "poses_60Hz", path, s) for s in range(n_subj)] if data.get("poses_60Hz") is not None else None
    t60 = [_array(data, "trans_60Hz", path, s) for s in range(n_subj)] if data.get("trans_60Hz") is not None else None
    return p60, t60, frame_ids


def _subject_list(data: dict, key: str, path: Path) -> list:
    value = data.get(key)
    if not isinstance(value, (list, tuple)) or len(value) == 0:
        raise DatasetError(f"{path}: field '{key}' must be a non-empty list with one entry per subject")
    return list(value)


def read_sequence(path: Path | str, split: str | None = None, root: Path | str | None = None) -> Sequence:
    """Load and validate one sequence pickle as the sequence record; every problem names the
    file and field. Images are looked for under ``root`` (default: the pickle's 3DPW root)."""
    path = Path(path)
    try:
        return _read_sequence(path, split, root)
    except DatasetError:
        raise
    except (TypeError, ValueError, IndexError, KeyError, AttributeError, OverflowError, MemoryError) as err:
        # A malformation the checks below did not foresee: still the file, not a traceback.
        raise DatasetError(f"{path}: malformed sequence file ({type(err).__name__}: {err})") from None
    except OSError as err:
        raise DatasetError(f"{path}: cannot use the sequence ({err.strerror or err})") from None


def _read_sequence(path: Path, split: str | None, root: Path | str | None) -> Sequence:
    try:
        data = safe_load(path)
    except UnsafePickleError as err:
        raise DatasetError(str(err)) from None
    except OSError as err:
        raise DatasetError(f"{path}: cannot read ({err})") from None
    except Exception as err:  # noqa: BLE001 - damaged bytes can fail inside any reconstructor
        raise DatasetError(f"{path}: not a readable sequence pickle ({type(err).__name__}: {err})") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a dict at the top level, got {type(data).__name__}")
    for key in ("poses", "trans", "betas", "cam_poses", "cam_intrinsics", "campose_valid"):
        if key not in data:
            raise DatasetError(f"{path}: missing field '{key}'")

    cam_poses = _array(data, "cam_poses", path)
    if cam_poses.ndim != 3 or cam_poses.shape[1:] != (4, 4) or len(cam_poses) == 0:
        raise DatasetError(f"{path}: field 'cam_poses' must have shape (N, 4, 4), got {cam_poses.shape}")
    n = cam_poses.shape[0]
    K = np.asarray(data["cam_intrinsics"], dtype=np.float64) if np.size(data["cam_intrinsics"]) == 9 else None
    if K is None or not np.isfinite(K).all() or K.flat[0] <= 0 or K.flat[4] <= 0:
        raise DatasetError(f"{path}: field 'cam_intrinsics' must be a finite 3x3 matrix with positive focal lengths")
    K = K.reshape(3, 3)

    n_subj = len(_subject_list(data, "poses", path))
    for key in ("trans", "betas", "campose_valid"):
        if len(_subject_list(data, key, path)) != n_subj:
            raise DatasetError(f"{path}: field '{key}' has {len(data[key])} subjects, 'poses' has {n_subj}")
    poses = [_array(data, "poses", path, s) for s in range(n_subj)]
    trans = [_array(data, "trans", path, s) for s in range(n_subj)]
    betas = []
    for s in range(n_subj):
        b = np.asarray(data["betas"][s], dtype=np.float64)
        if b.ndim != 1 or b.size < 10:
            raise DatasetError(
                f"{path}: field 'betas' (subject {s}) must be one row of at least 10 finite values, got shape {b.shape}"
            )
        betas.append(b[:10].copy())
    valid = []
    for s in range(n_subj):
        v = np.asarray(data["campose_valid"][s]).reshape(-1)
        valid.append(v.astype(bool) if v.dtype.kind in "biuf" else v)
    genders = data.get("genders", ["n"] * n_subj)
    if (
        not isinstance(genders, (list, tuple))
        or len(genders) != n_subj
        or not all(isinstance(g, (str, bytes)) for g in genders)
    ):
        raise DatasetError(f"{path}: field 'genders' must be a list of {n_subj} strings ('m', 'f' or 'n')")
    genders = [g.decode() if isinstance(g, bytes) else g for g in genders]

    for key in ("jointPositions", "poses2d", "poses_60Hz", "trans_60Hz"):  # optional, one entry per subject
        if data.get(key) is not None and len(_subject_list(data, key, path)) != n_subj:
            raise DatasetError(f"{path}: field '{key}' has {len(data[key])} subjects, 'poses' has {n_subj}")
    joints = None
    if data.get("jointPositions") is not None:  # (N, 72): SMPL's 24 joints, x y z each
        joints = [_array(data, "jointPositions", path, s) for s in range(n_subj)]
        joints = [j.reshape(len(j), 24, 3) if j.shape[1:] == (72,) else j for j in joints]
    poses2d = None
    if data.get("poses2d") is not None:  # OpenPose detections: x, y, confidence of COCO's 18 joints
        poses2d = [_array(data, "poses2d", path, s) for s in range(n_subj)]
    p60, t60, frame_ids = _read_60hz(data, path, n_subj)
    fps = check_fps(path, data.get("fps", FPS))

    name = data.get("sequence", path.stem)
    if isinstance(name, bytes):
        name = name.decode("utf-8", "replace")
    name = check_name(path, name, "sequence")
    off = ~(np.abs(cam_poses[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) <= 1e-9)
    if off.any():
        raise DatasetError(
            f"{path}: field 'cam_poses' must be rigid transforms (last row 0, 0, 0, 1) at frame {int(np.argmax(off))}"
        )
    subjects = tuple(
        Subject(
            "smpl",
            betas[s],
            genders[s],
            poses[s],
            trans[s],
            valid[s],
            joints[s] if joints else None,
            poses2d[s] if poses2d else None,
            p60[s] if p60 else None,
            t60[s] if t60 else None,
        )
        for s in range(n_subj)
    )
    cameras = Cameras(np.repeat(K[None], n, axis=0), cam_poses[:, :3, :3].copy(), cam_poses[:, :3, 3].copy())
    root = Path(root) if root is not None else path.parent.parent.parent
    image_dir = root / "imageFiles" / name
    frames, size = None, None
    if image_dir.is_dir():
        frames = ImageFiles(tuple(image_dir / IMAGE_NAME.format(f) for f in range(n)))
        if frames.paths[0].exists():
            try:
                with Image.open(frames.paths[0]) as im:
                    size = im.size
            except IMAGE_ERRORS as err:
                raise DatasetError(f"{frames.paths[0]}: unreadable image ({type(err).__name__}: {err})") from None
    record = Sequence(
        name=name,
        split=split or path.parent.name,
        path=path,
        fps=fps,
        subjects=subjects,
        cameras=cameras,
        frames=frames,
        image_size=size,
        frame_60hz=frame_ids,
        scene=_scene(data, path),
    )
    return validate_sequence(record, FIELDS)


def _scene(data: dict, path: Path) -> SceneSpec | None:
    """``blanketgen_scene``: a synthetic sequence's scene (blanketgen.synth); 3DPW's own
    pickles have none."""
    try:
        return parse_scene(data.get("blanketgen_scene"), path)
    except ValueError as err:
        raise DatasetError(str(err)) from None


def list_sequences(
    root: Path | str, splits: tuple[str, ...] = SPLITS, names: set[str] | None = None
) -> list[tuple[str, Path]]:
    """(split, pickle path) pairs under ``ROOT/sequenceFiles``, sorted for reproducibility."""
    root = Path(root)
    base = root / "sequenceFiles"
    if not base.is_dir():
        raise DatasetError(f"{root}: not a 3DPW root (no sequenceFiles/ folder)")
    out = []
    for split in splits:
        if split not in SPLITS:
            raise DatasetError(f"unknown split '{split}'; allowed: {', '.join(SPLITS)}")
        for p in sorted((base / split).glob("*.pkl")):
            if names is None or p.stem in names:
                out.append((split, p))
    if names is not None:
        missing = names - {p.stem for _, p in out}
        if missing:
            raise DatasetError(
                f"{root}: sequences not found in splits {','.join(splits)}: {', '.join(sorted(missing))}"
            )
    return out


def write_sequence(root: Path | str, split: str, seq: dict) -> Path:
    """Write a sequence dict in 3DPW's pickle layout (protocol 2, as the originals)."""
    root = Path(root)
    out = root / "sequenceFiles" / split / f"{seq['sequence']}.pkl"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(out, "wb") as fh:
        pickle.dump(seq, fh, protocol=2)
    return out
