"""SLP (Simultaneously-collected multimodal Lying Pose), read as an evaluation set: its RGB
frames under the three cover conditions and the one set of 14 LSP joints they share.

Layout (docs/datasets/slp.md): ``ROOT/{danaLab,simLab}/<subject:05d>/joints_gt_RGB.mat`` and
``.../RGB/{uncover,cover1,cover2}/image_<frame:06d>.png``, subjects and frames 1-based. The
.mat holds ``joints_gt`` (3, 14, frames): x, y in 1-based MATLAB pixels, then ``if_occluded``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LABS = ("danaLab", "simLab")
CONDITIONS = ("uncover", "cover1", "cover2")
LSP14 = (
    "right_ankle",
    "right_knee",
    "right_hip",
    "left_hip",
    "left_knee",
    "left_ankle",
    "right_wrist",
    "right_elbow",
    "right_shoulder",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "thorax",
    "head_top",
)
THORAX, HEAD_TOP = LSP14.index("thorax"), LSP14.index("head_top")
DANALAB_TRAIN = 90  # danaLab's subjects 1-90 train, 91-102 test; simLab is test only
JOINTS_FILE = "joints_gt_RGB.mat"
IMAGE_NAME = "image_{:06d}.png"


class SLPError(ValueError):
    """An SLP root the reader cannot use; the message names the file or the option."""


@dataclass(frozen=True)
class Sample:
    """One RGB frame of one subject under one cover condition, with its labels."""

    subject: str  # "danaLab/00091"
    condition: str  # uncover, cover1 or cover2
    frame: int  # 1-based, as in the file name
    image: Path
    joints: np.ndarray  # (14, 2) LSP-14, 0-based image pixels
    occluded: np.ndarray  # (14,) bool, the label's third row

    @property
    def visible(self) -> np.ndarray:
        return ~self.occluded

    @property
    def key(self) -> str:
        """The image path relative to the root, with '/': the sample's id in prediction files."""
        return f"{self.subject}/RGB/{self.condition}/{IMAGE_NAME.format(self.frame)}"


def present_subjects(root: Path) -> list[str]:
    """Every ``LAB/NNNNN`` folder under the root, in order."""
    root = Path(root)
    found = [
        f"{lab}/{d.name}"
        for lab in LABS
        if (root / lab).is_dir()
        for d in sorted((root / lab).iterdir())
        if d.is_dir() and d.name.isdigit()
    ]
    if not found:
        raise SLPError(f"{root}: no danaLab/NNNNN or simLab/NNNNN subject folders (the SLP root holds danaLab/)")
    return found


def _in_split(subject: str, split: str) -> bool:
    lab, number = subject.split("/")
    test = lab == "simLab" or int(number) > DANALAB_TRAIN
    return test if split == "test" else not test


def select_subjects(root: Path, subjects: str | None = None, split: str | None = None) -> list[str]:
    """The subjects to read: ``subjects`` is a comma list of ``LAB``, ``LAB/N`` or ``LAB/N-M``
    (numbers as in the folder names); ``split`` train or test keeps SLP's split of those."""
    present = present_subjects(root)
    chosen = present if subjects is None else _pick(present, subjects, Path(root))
    if split is not None:
        if split not in ("train", "test"):
            raise SLPError(f"--split {split}: SLP has train (danaLab 1-{DANALAB_TRAIN}) and test (the rest, simLab)")
        chosen = [s for s in chosen if _in_split(s, split)]
    if not chosen:
        raise SLPError(f"{root}: no subject left of {subjects or 'those present'} in split {split}")
    return chosen


def _pick(present: list[str], spec: str, root: Path) -> list[str]:
    wanted: list[str] = []
    for item in (s.strip() for s in spec.split(",") if s.strip()):
        lab, _, numbers = item.partition("/")
        if lab not in LABS:
            raise SLPError(f"--subjects {item}: the lab must be one of {', '.join(LABS)} (LAB, LAB/N or LAB/N-M)")
        lo, _, hi = numbers.partition("-")
        try:
            first, last = (int(lo), int(hi or lo)) if lo else (1, 10**6)
        except ValueError:
            raise SLPError(f"--subjects {item}: expected LAB, LAB/N or LAB/N-M with whole numbers") from None
        hits = [s for s in present if s.startswith(lab + "/") and first <= int(s.split("/")[1]) <= last]
        if not hits:
            raise SLPError(f"--subjects {item}: no such subject folder under {root / lab}")
        wanted += [s for s in hits if s not in wanted]
    return wanted


def read_joints(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A subject's ``joints_gt_RGB.mat`` -> joints (frames, 14, 2) 0-based px, occluded (frames, 14)."""
    import scipy.io
    from scipy.io.matlab import MatReadError

    if not path.is_file():
        raise SLPError(f"{path}: missing (each subject folder holds {JOINTS_FILE})")
    try:
        mat = scipy.io.loadmat(path)
    except (MatReadError, ValueError, TypeError, IndexError, OSError, EOFError) as err:  # what a damaged file raises
        raise SLPError(f"{path}: not a readable MATLAB file ({type(err).__name__}: {err})") from None
    if "joints_gt" not in mat:
        raise SLPError(f"{path}: no variable 'joints_gt' (has {', '.join(k for k in mat if not k.startswith('__'))})")
    gt = np.asarray(mat["joints_gt"])
    if gt.ndim != 3 or gt.shape[:2] != (3, 14) or gt.shape[2] == 0 or not np.issubdtype(gt.dtype, np.number):
        raise SLPError(f"{path}: joints_gt has shape {gt.shape} ({gt.dtype}), expected (3, 14, frames) numbers")
    gt = gt.astype(np.float64).transpose(2, 1, 0)  # (frames, 14, 3), as SLP_RD does
    if not np.isfinite(gt).all():
        raise SLPError(f"{path}: joints_gt holds NaN or inf")
    return gt[..., :2] - 1.0, gt[..., 2] != 0


def read_samples(
    root: Path, subjects: Iterable[str], conditions: Iterable[str] = CONDITIONS, check_images: bool = True
) -> list[Sample]:
    """Every (subject, condition, frame) of the subjects, in that order; with ``check_images``
    a missing frame is an error naming it."""
    root = Path(root)
    out = []
    for subject in subjects:
        joints, occluded = read_joints(root / subject / JOINTS_FILE)
        for cond in conditions:
            for f in range(len(joints)):
                s = Sample(
                    subject,
                    cond,
                    f + 1,
                    root / subject / "RGB" / cond / IMAGE_NAME.format(f + 1),
                    joints[f],
                    occluded[f],
                )
                if check_images and not s.image.is_file():
                    raise SLPError(f"{s.image}: missing ({root / subject / JOINTS_FILE} labels {len(joints)} frames)")
                out.append(s)
    return out


def read_image(path: Path) -> np.ndarray:
    """An SLP frame as (H, W, 3) uint8 RGB."""
    from PIL import Image

    try:
        with Image.open(path) as img:
            return np.asarray(img.convert("RGB"))
    except OSError as err:
        raise SLPError(f"{path}: cannot read the frame ({err})") from None
