"""The one check of a sequence record (datasets.sequence), whichever reader made it: shapes,
finite values, valid masks, cameras, frame sources. A bad field is one DatasetError line
naming the file, the field as that file spells it, the subject and the frame.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping

import numpy as np

from blanketgen.datasets.sequence import BODY_MODELS, POSE_SIZE, ImageFiles, Sequence, VideoFile


class DatasetError(ValueError):
    """A dataset file that cannot be used, with the file, field and frame named. Always one
    line (a library's multi-line message is folded), so logs and terminals stay greppable."""

    def __init__(self, message: object) -> None:
        super().__init__(" ".join(str(message).split()))


# The record's fields; a reader maps them to its file's names (``{s}``: the subject's index,
# when the file spells it in the name).
RECORD_FIELDS = (
    "name",
    "fps",
    "image_size",
    "frames",
    "frame_60hz",
    "K",
    "R",
    "t",
    "dist",
    "model",
    "gender",
    "betas",
    "poses",
    "trans",
    "valid",
    "joints_world",
    "poses2d",
    "poses_60hz",
    "trans_60hz",
    "root_world",
)


class _Names:
    def __init__(self, path: object, names: Mapping[str, str] | None) -> None:
        self.path, self.names = path, {k: k for k in RECORD_FIELDS} | dict(names or {})

    def field(self, key: str, subject: int | None = None) -> str:
        name = self.names[key]
        if "{s}" in name:
            return f"field '{name.format(s=subject)}'"
        return f"field '{name}'" + (f" (subject {subject})" if subject is not None else "")

    def fail(self, key: str, message: str, subject: int | None = None) -> DatasetError:
        return DatasetError(f"{self.path}: {self.field(key, subject)} {message}")


def _array(
    f: _Names, key: str, value: object, tail: tuple[int, ...], n: int | None, subject: int | None = None
) -> np.ndarray:
    """A float array of shape (n, *tail) (any length when n is None) with finite values."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise f.fail(key, f"is not numeric (dtype {arr.dtype})", subject)
    if arr.ndim != 1 + len(tail) or tuple(arr.shape[1:]) != tail:
        shape = ", ".join(("N", *map(str, tail)))
        raise f.fail(key, f"must have shape ({shape}), got {arr.shape}", subject)
    if n is not None and arr.shape[0] != n:
        raise f.fail(key, f"has {arr.shape[0]} frames, {f.names['R']} has {n}", subject)
    bad = ~np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=1)
    if bad.any():
        raise f.fail(key, f"holds NaN or infinite values at frame {int(np.argmax(bad))}", subject)
    return arr


def _indices(f: _Names, key: str, value: object, n: int, increasing: bool) -> np.ndarray:
    ids = np.asarray(value)
    if ids.shape != (n,) or ids.dtype.kind not in "iu" or (ids < 0).any() or (increasing and (np.diff(ids) <= 0).any()):
        order = "increasing " if increasing else ""
        raise f.fail(key, f"must be {n} {order}non-negative whole numbers (one per frame), got shape {ids.shape}")
    return ids


def check_name(path: object, name: object, field: str = "name") -> str:
    """The sequence's name, which names its output folders: a plain folder name."""
    if (
        not isinstance(name, str)
        or not name
        or len(name) > 200
        or "/" in name
        or "\\" in name
        or name in (".", "..")
        or not name.isprintable()
    ):
        raise DatasetError(
            f"{path}: field '{field}' must be the sequence's name (a plain folder name), got {str(name)[:40]!r}"
        )
    return name


def check_fps(path: object, fps: object, field: str = "fps") -> float:
    """The video frame rate, Hz."""
    if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not 1.0 <= float(fps) <= 1000.0:
        raise DatasetError(
            f"{path}: field '{field}' must be the video frame rate in [1, 1000] Hz, got {str(fps)[:40]!r}"
        )
    return float(fps)


def _check_cameras(f: _Names, seq: Sequence) -> int:
    cams = seq.cameras
    R = _array(f, "R", cams.R, (3, 3), None)
    n = R.shape[0]
    if n == 0:
        raise f.fail("R", "has no frames")
    _array(f, "t", cams.t, (3,), n)
    K = _array(f, "K", cams.K, (3, 3), n)
    bad = (K[:, 0, 0] <= 0) | (K[:, 1, 1] <= 0) | (np.abs(K[:, 2] - [0.0, 0.0, 1.0]).max(axis=1) > 1e-9)
    if bad.any():
        raise f.fail("K", f"must have positive focal lengths and last row 0, 0, 1 at frame {int(np.argmax(bad))}")
    if cams.dist is not None:
        width = np.shape(cams.dist)[-1] if np.ndim(cams.dist) == 2 else 5
        _array(f, "dist", cams.dist, (12 if width == 12 else 5,), n)
    return n


def _check_subjects(f: _Names, seq: Sequence, n: int) -> None:
    if not seq.subjects:
        raise f.fail("poses", "has no subjects")
    for s, sb in enumerate(seq.subjects):
        if sb.model not in BODY_MODELS:
            raise f.fail("model", f"must be one of {', '.join(BODY_MODELS)}, got {str(sb.model)[:40]!r}", s)
        if not isinstance(sb.gender, str) or not sb.gender:
            raise f.fail("gender", f"must be 'm', 'f' or 'n', got {str(sb.gender)[:40]!r}", s)
        betas = np.asarray(sb.betas)
        if betas.ndim != 1 or betas.size == 0 or betas.dtype.kind not in "fiu" or not np.isfinite(betas).all():
            raise f.fail("betas", f"must be one row of finite shape coefficients, got shape {betas.shape}", s)
        _array(f, "poses", sb.poses, (POSE_SIZE[sb.model],), n, s)
        _array(f, "trans", sb.trans, (3,), n, s)
        valid = np.asarray(sb.valid)
        if valid.shape != (n,) or valid.dtype != bool:
            raise f.fail("valid", f"must be {n} booleans (one per frame), got {valid.dtype} of shape {valid.shape}", s)
        if sb.joints_world is not None:
            joints = np.asarray(sb.joints_world)
            if joints.ndim != 3 or joints.shape[2] != 3:
                raise f.fail("joints_world", f"must have shape (N, J, 3), got {joints.shape}", s)
            _array(f, "joints_world", joints, tuple(joints.shape[1:]), n, s)
        if sb.poses2d is not None:
            _array(f, "poses2d", sb.poses2d, (3, 18), n, s)
        if sb.root_world is not None:
            _array(f, "root_world", sb.root_world, (3,), n, s)
        if (sb.poses_60hz is None) != (sb.trans_60hz is None):
            raise f.fail("poses_60hz", f"and {f.field('trans_60hz', s)} come together; only one is given", s)
        if sb.poses_60hz is not None:
            p60 = _array(f, "poses_60hz", sb.poses_60hz, (POSE_SIZE[sb.model],), None, s)
            t60 = _array(f, "trans_60hz", sb.trans_60hz, (3,), None, s)
            if len(t60) != len(p60):
                raise f.fail("trans_60hz", f"has {len(t60)} samples, {f.field('poses_60hz', s)} has {len(p60)}", s)
            if seq.frame_60hz is not None and len(seq.frame_60hz) and int(np.max(seq.frame_60hz)) >= len(p60):
                raise f.fail(
                    "frame_60hz",
                    f"points at 60 Hz sample {int(np.max(seq.frame_60hz))}, but {f.field('poses_60hz', s)} has "
                    f"{len(p60)}",
                )


def _check_rotations(f: _Names, seq: Sequence) -> None:
    """R is a rotation on every frame some subject vouches for (the others are never used)."""
    R = np.asarray(seq.cameras.R, dtype=np.float64)
    used = np.any([sb.valid for sb in seq.subjects], axis=0)
    off = np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2)) > 1e-3
    off = (off | (np.linalg.det(R) < 0)) & used
    if off.any():
        raise f.fail("R", f"must be a rotation (orthonormal rows, determinant +1) at frame {int(np.argmax(off))}")


def validate_sequence(seq: Sequence, names: Mapping[str, str] | None = None) -> Sequence:
    """``seq`` when every field is usable, else a DatasetError naming the first bad one;
    ``names`` maps record fields (RECORD_FIELDS) to the reader's file's names for them."""
    f = _Names(seq.path, names)
    check_name(f.path, seq.name, f.names["name"])
    check_fps(f.path, seq.fps, f.names["fps"])
    n = _check_cameras(f, seq)
    if seq.frame_60hz is not None:
        _indices(f, "frame_60hz", seq.frame_60hz, n, increasing=True)
    _check_subjects(f, seq, n)
    _check_rotations(f, seq)
    if seq.image_size is not None and (
        len(seq.image_size) != 2 or not all(isinstance(v, int) and 0 < v < 1 << 16 for v in seq.image_size)
    ):
        raise f.fail("image_size", f"must be (width, height) in pixels, got {str(seq.image_size)[:40]}")
    if isinstance(seq.frames, ImageFiles) and len(seq.frames.paths) != n:
        raise f.fail("frames", f"name {len(seq.frames.paths)} images, {f.names['R']} has {n} frames")
    if isinstance(seq.frames, VideoFile):
        _indices(f, "frames", seq.frames.indices, n, increasing=False)
    return seq
