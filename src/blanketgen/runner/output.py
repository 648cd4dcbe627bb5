"""The output folder: where each video goes, the guard against writing into a folder that
is not ours, and disk errors a user can act on."""

from __future__ import annotations

import errno
from pathlib import Path

from blanketgen.datasets.pw3d import DatasetError
from blanketgen.runner.tasks import ALL

_MARKER = ".blanketgen"


class RunInterrupted(RuntimeError):
    """SIGINT or a failed task: finished work is kept, the run can be resumed."""


def video_name(seq: str, subject: int, start: int) -> str:
    return f"{seq}_all_f{start:05d}" if subject == ALL else f"{seq}_p{subject}_f{start:05d}"


def video_dir(out: Path, split: str, seq: str, subject: int, start: int) -> Path:
    return Path(out) / "imageFiles" / split / seq / video_name(seq, subject, start)


def layers_dir(frames_dir: Path) -> Path:
    """Where output.layers writes a video's blanket layers: ``OUT/layers/...`` mirrors the
    frames' ``OUT/imageFiles/...`` (a ``.partial`` folder maps to its ``.partial`` twin)."""
    d = Path(frames_dir)
    out = d.parents[3]
    return out / "layers" / d.relative_to(out / "imageFiles")


def partial_dir(out: Path, split: str, seq: str, subject: int, start: int) -> Path:
    """Where a video's frames are rendered before the finished video is renamed into place."""
    d = video_dir(out, split, seq, subject, start)
    return d.with_name(d.name + ".partial")


def prepare_output(out: Path, root: Path) -> None:
    """Refuse to write into a folder that is not ours (or into the input)."""
    out = Path(out).resolve()
    if out == Path(root).resolve():
        raise DatasetError(f"--out {out} would write inside the input root {root}")
    if out.exists() and any(out.iterdir()) and not (out / _MARKER).exists():
        raise DatasetError(f"--out {out} exists, is not empty and was not made by BlanketGen; choose another folder")
    out.mkdir(parents=True, exist_ok=True)
    (out / _MARKER).write_text("BlanketGen output folder\n")


def disk_error(err: OSError, out: Path) -> RunInterrupted:
    if err.errno == errno.ENOSPC:
        return RunInterrupted(
            f"disk full writing under {out} ({err.filename or err}); finished videos are kept: "
            "free some space and re-run the same command to resume"
        )
    return RunInterrupted(
        f"cannot write under {out}: {err}; finished videos are kept, re-run the same command to resume"
    )
