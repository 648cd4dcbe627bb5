"""BlanketGen's sequence file (``--dataset sequence``): one ``.npz`` per sequence that any
capture can be converted into, read as the sequence record (datasets.sequence).

An ``.npz`` is a zip archive of ``.npy`` arrays; this one also holds ``header.json`` (the
format, version, names and frame source). Every array has a fixed name (FIELDS), so a
writer in any language needs a zip and an ``.npy`` writer. The schema is on the docs page
docs/datasets/sequence-format.md.
"""

from __future__ import annotations

import json
import os
import re
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from blanketgen.atomic import atomic_file
from blanketgen.datasets.pw3d import IMAGE_ERRORS
from blanketgen.datasets.scene_spec import SceneSpec, parse_scene
from blanketgen.datasets.sequence import Cameras, ImageFiles, Sequence, Subject, VideoFile
from blanketgen.datasets.validate import DatasetError, check_fps, check_name, validate_sequence

FORMAT = "blanketgen-sequence"
VERSION = 1
SUFFIX = ".npz"
HEADER = "header.json"
HEADER_KEYS = ("format", "version", "name", "split", "fps", "image_size", "frames", "subjects", "scene")
# The file's names for the record's fields (datasets.validate.RECORD_FIELDS): header keys
# and array members ({s}: the subject's index).
FIELDS = {
    "name": "name",
    "fps": "fps",
    "image_size": "image_size",
    "frames": "frames/indices",
    "frame_60hz": "frame_60hz",
    "K": "camera/K",
    "R": "camera/R",
    "t": "camera/t",
    "dist": "camera/dist",
    "model": "subjects/{s}/model",
    "gender": "subjects/{s}/gender",
    "betas": "subjects/{s}/betas",
    "poses": "subjects/{s}/poses",
    "trans": "subjects/{s}/trans",
    "valid": "subjects/{s}/valid",
    "joints_world": "subjects/{s}/joints_world",
    "poses2d": "subjects/{s}/poses2d",
    "poses_60hz": "subjects/{s}/poses_60hz",
    "trans_60hz": "subjects/{s}/trans_60hz",
}
SUBJECT_ARRAYS = ("betas", "poses", "trans", "valid", "joints_world", "poses2d", "poses_60hz", "trans_60hz")
_PATTERN = re.compile(r"^[^{}]*\{frame(:0[1-9]d)?\}[^{}]*$")


def write_sequence_file(seq: Sequence, path: Path | str) -> Path:
    """Write ``seq`` as a sequence file; its frames are referenced relative to the file."""
    path = Path(path)
    validate_sequence(seq)
    arrays: dict[str, np.ndarray] = {"camera/K": seq.cameras.K, "camera/R": seq.cameras.R, "camera/t": seq.cameras.t}
    if seq.cameras.dist is not None:
        arrays["camera/dist"] = seq.cameras.dist
    if seq.frame_60hz is not None:
        arrays["frame_60hz"] = np.asarray(seq.frame_60hz, dtype=np.int64)
    frames: dict[str, Any] | None = None
    if isinstance(seq.frames, ImageFiles):
        pattern, first = _image_pattern(seq.frames.paths, path.parent)
        frames = {"images": pattern, "first": first}
    elif isinstance(seq.frames, VideoFile):
        frames = {"video": _relative(seq.frames.path, path.parent)}
        arrays["frames/indices"] = np.asarray(seq.frames.indices, dtype=np.int64)
    for s, sb in enumerate(seq.subjects):
        for key in SUBJECT_ARRAYS:
            if getattr(sb, key) is not None:
                arrays[f"subjects/{s}/{key}"] = np.asarray(getattr(sb, key))
    header = {
        "format": FORMAT,
        "version": VERSION,
        "name": seq.name,
        "split": seq.split,
        "fps": seq.fps,
        "image_size": list(seq.image_size) if seq.image_size else None,
        "frames": frames,
        "subjects": [{"model": sb.model, "gender": sb.gender} for sb in seq.subjects],
        "scene": _scene_dict(seq.scene),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(HEADER, json.dumps(header, indent=1))
        for key, value in arrays.items():
            with zf.open(key + ".npy", "w") as member:
                np.lib.format.write_array(member, np.ascontiguousarray(value), allow_pickle=False)
    return path


def read_header(path: Path | str) -> dict[str, Any]:
    """The file's ``header.json``, its format and version checked."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            header = json.loads(zf.read(HEADER))
    except KeyError:
        raise DatasetError(f"{path}: no {HEADER} in the archive; not a {FORMAT} file") from None
    except (zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DatasetError(f"{path}: not a {FORMAT} file (a zip of {HEADER} and .npy arrays): {err}") from None
    except OSError as err:
        raise DatasetError(f"{path}: cannot read ({err.strerror or err})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise DatasetError(f"{path}: field 'format' must be {FORMAT!r}")
    if header.get("version") != VERSION:
        raise DatasetError(f"{path}: field 'version' is {header.get('version')!r}; this BlanketGen reads {VERSION}")
    unknown = sorted(set(header) - set(HEADER_KEYS))
    if unknown:
        raise DatasetError(
            f"{path}: field '{unknown[0]}' is not in version {VERSION}; allowed: {', '.join(HEADER_KEYS)}"
        )
    return header


def read_sequence_file(path: Path | str, split: str | None = None) -> Sequence:
    """Load and validate one sequence file as the sequence record; every problem is one line
    naming the file and the field (and the subject and frame)."""
    path = Path(path)
    header = read_header(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files if k != HEADER}
    except (ValueError, OSError, zipfile.BadZipFile) as err:
        raise DatasetError(f"{path}: an array cannot be read ({' '.join(str(err).split())})") from None
    subjects_meta = header.get("subjects")
    if not isinstance(subjects_meta, list) or not subjects_meta or not all(isinstance(m, dict) for m in subjects_meta):
        raise DatasetError(f"{path}: field 'subjects' must be a non-empty list of {{model, gender}}")
    known = {"camera/K", "camera/R", "camera/t", "camera/dist", "frame_60hz", "frames/indices"}
    known |= {f"subjects/{s}/{k}" for s in range(len(subjects_meta)) for k in SUBJECT_ARRAYS}
    for key in sorted(arrays):
        if key not in known:
            raise DatasetError(
                f"{path}: array '{key}' is not in version {VERSION} (or names a subject not in 'subjects')"
            )
    for key in ("camera/K", "camera/R", "camera/t"):
        if key not in arrays:
            raise DatasetError(f"{path}: missing field '{key}'")
    subjects = []
    for s, meta in enumerate(subjects_meta):
        got = {k: arrays.get(f"subjects/{s}/{k}") for k in SUBJECT_ARRAYS}
        for key in ("betas", "poses", "trans", "valid"):
            if got[key] is None:
                raise DatasetError(f"{path}: missing field 'subjects/{s}/{key}'")
        subjects.append(
            Subject(meta.get("model"), got["betas"], meta.get("gender"), got["poses"], got["trans"], **_rest(got))  # type: ignore[arg-type]
        )
    frames = _frames(header.get("frames"), arrays.get("frames/indices"), path, len(arrays["camera/R"]))
    image_size = header.get("image_size")
    if image_size is None:
        size = _first_image_size(frames)
    elif isinstance(image_size, list):
        size = tuple(image_size)
    else:
        raise DatasetError(f"{path}: field 'image_size' must be [width, height] in pixels or null")
    try:
        scene = parse_scene(header.get("scene"), path)
    except ValueError as err:
        raise DatasetError(str(err)) from None
    record = Sequence(
        name=check_name(path, header.get("name")),
        split=split or _split(header.get("split"), path),
        path=path,
        fps=check_fps(path, header.get("fps")),
        subjects=tuple(subjects),
        cameras=Cameras(arrays["camera/K"], arrays["camera/R"], arrays["camera/t"], arrays.get("camera/dist")),
        frames=frames,
        image_size=size,
        frame_60hz=arrays.get("frame_60hz"),
        scene=scene,
    )
    return validate_sequence(record, FIELDS)


def _rest(got: dict[str, np.ndarray | None]) -> dict[str, np.ndarray | None]:
    valid = got["valid"]
    assert valid is not None
    if valid.dtype.kind in "iu" and np.isin(valid, (0, 1)).all():  # 0/1 from a writer without booleans
        valid = valid.astype(bool)
    return {"valid": valid, **{k: got[k] for k in ("joints_world", "poses2d", "poses_60hz", "trans_60hz")}}


def _split(value: object, path: Path) -> str:
    if not isinstance(value, str) or not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", value):
        raise DatasetError(f"{path}: field 'split' must be a plain name such as train, validation or test")
    return value


def _frames(spec: object, indices: np.ndarray | None, path: Path, n: int) -> ImageFiles | VideoFile | None:
    if spec is None:
        return None
    if isinstance(spec, dict) and set(spec) <= {"images", "first"} and isinstance(spec.get("images"), str):
        pattern, first = spec["images"], spec.get("first", 0)
        if not _PATTERN.match(pattern) or isinstance(first, bool) or not isinstance(first, int) or first < 0:
            raise DatasetError(
                f"{path}: field 'frames' must name images as a pattern with one {{frame}} or {{frame:05d}}-style "
                f"placeholder and a non-negative 'first', got {str(spec)[:80]}"
            )
        base = path.parent
        return ImageFiles(tuple(Path(os.path.normpath(base / pattern.format(frame=first + f))) for f in range(n)))
    if isinstance(spec, dict) and set(spec) == {"video"} and isinstance(spec["video"], str):
        if indices is None:
            raise DatasetError(f"{path}: missing field 'frames/indices' (the video frame of each sequence frame)")
        return VideoFile(Path(os.path.normpath(path.parent / spec["video"])), indices)
    raise DatasetError(f"{path}: field 'frames' must be {{'images': PATTERN, 'first': N}}, {{'video': FILE}} or null")


def _first_image_size(frames: ImageFiles | VideoFile | None) -> tuple[int, int] | None:
    if not isinstance(frames, ImageFiles) or not frames.paths[0].exists():
        return None
    try:
        with Image.open(frames.paths[0]) as im:
            return im.size
    except IMAGE_ERRORS as err:
        raise DatasetError(f"{frames.paths[0]}: unreadable image ({type(err).__name__}: {err})") from None


def _relative(target: Path, base: Path) -> str:
    """``target`` relative to ``base`` (absolute where no relative path exists)."""
    try:
        return Path(os.path.relpath(Path(target).absolute(), Path(base).absolute())).as_posix()
    except ValueError:  # another drive
        return Path(target).absolute().as_posix()


def _image_pattern(paths: tuple[Path, ...], base: Path) -> tuple[str, int]:
    """The pattern and first number that name ``paths``: the last run of digits in the first
    file's name counts up one a frame."""
    first_path = paths[0]
    for m in reversed(list(re.finditer(r"\d+", first_path.name))):
        width, first = len(m.group()), int(m.group())
        name = first_path.name[: m.start()] + f"{{frame:0{width}d}}" + first_path.name[m.end() :]
        if width < 10 and all(p == p.with_name(name.format(frame=first + i)) for i, p in enumerate(paths)):
            folder = _relative(first_path.parent, base)
            return f"{folder}/{name}" if folder != "." else name, first
    raise DatasetError(f"{first_path}: the frames' file names do not count up one a frame; cannot write a pattern")


def _scene_dict(scene: SceneSpec | None) -> dict[str, Any] | None:
    """The scene as parse_scene reads it (datasets.scene_spec)."""
    if scene is None:
        return None
    out: dict[str, Any] = {**scene.protocol, "synthetic": scene.synthetic, "bip": scene.bip, "hand": scene.hand}
    out["blanket_color"] = list(scene.blanket_color) if scene.blanket_color else None
    out["bed"] = asdict(scene.bed) if scene.bed else None
    out["pillow"] = asdict(scene.pillow) if scene.pillow else None
    for name in ("cloth", "qc", "render"):
        if scene.section(name):
            out[name] = scene.section(name)
    return out


def list_sequence_files(
    sources: list[Path], splits: tuple[str, ...] | None = None, names: set[str] | None = None
) -> list[tuple[str, Path]]:
    """(split, file) pairs: every ``*.npz`` in the folders and the files in ``sources``, in
    the given splits (all when None) and named in ``names`` (all when None)."""
    files: list[Path] = []
    for src in map(Path, sources):
        if src.is_dir():
            files += sorted(src.glob(f"*{SUFFIX}"))
        elif src.is_file():
            files.append(src)
        else:
            raise DatasetError(f"{src}: no such sequence file or folder")
    out: list[tuple[str, Path]] = []
    seen: dict[tuple[str, str], Path] = {}
    for f in files:
        header = read_header(f)
        name, split = check_name(f, header.get("name")), _split(header.get("split"), f)
        if (splits is None or split in splits) and (names is None or name in names):
            if (split, name) in seen:
                raise DatasetError(f"{f}: sequence {split}/{name} is also in {seen[split, name]}; names must differ")
            out.append((split, f))
            seen[split, name] = f
    seen_names = {name for _, name in seen}
    missing = (names or set()) - seen_names
    if missing:
        raise DatasetError(f"sequences not found in {', '.join(map(str, sources))}: {', '.join(sorted(missing))}")
    if not out:
        raise DatasetError(
            f"no sequence files ({SUFFIX}) in splits {','.join(splits or ())} under {', '.join(map(str, sources))}"
        )
    return out
