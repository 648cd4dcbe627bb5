"""Everything about one sequence that every task of it needs: posed bodies, camera tracks,
frames too fast to simulate. Built the same way (deterministically) by the driver, which
plans the tasks, and by each worker, which runs them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.body.base import BodyModel, PosedBodies
from blanketgen.body.checks import skeleton_problem
from blanketgen.body.hands import check_hand
from blanketgen.body.skeleton import forward_kinematics, rest_skeleton
from blanketgen.camera import Intrinsics, interpolate_gaps
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import IMAGE_ERRORS, DatasetError, Pw3dSequence, read_sequence
from blanketgen.simulate.quality import collider_speed_limit, max_body_speed

log = logging.getLogger(__name__)


@dataclass
class CameraTrack:
    """One subject's camera: 3DPW's poses with short invalid gaps interpolated."""

    extrinsics: np.ndarray  # (N, 4, 4)
    usable: np.ndarray  # (N,) valid or interpolated
    interpolated: np.ndarray  # (N,)


@dataclass
class SequenceContext:
    seq: Pw3dSequence
    K: Intrinsics  # at the output size
    n: int  # frames used (max_frames applied)
    bodies: list[PosedBodies]
    between: list[PosedBodies | None]  # half a frame earlier, from the 60 Hz poses
    tracks: list[CameraTrack]
    fast: list[np.ndarray]  # (n,) frames each subject moves into too fast for the cloth
    root_rest: list[np.ndarray]

    fps: float = 30.0  # the input's video frame rate
    body_model: str = "anny"  # the body model's name (BodyModel.name)

    @property
    def substeps(self) -> int:
        return 2 if all(b is not None for b in self.between) else 1

    def between_samples(self) -> list[PosedBodies | None]:
        """The in-between bodies when every subject has them (60 Hz), else none at all."""
        return list(self.between) if self.substeps == 2 else [None] * len(self.bodies)


def valid_runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """Half-open [start, end) runs of True in a per-frame validity mask."""
    v = np.concatenate([[False], np.asarray(valid, dtype=bool), [False]])
    d = np.diff(v.astype(int))
    return list(zip(np.where(d == 1)[0].tolist(), np.where(d == -1)[0].tolist(), strict=False))


def build_context(cfg: BlanketGenConfig, body: BodyModel, pkl: Path, split: str, root: Path) -> SequenceContext:
    seq = read_sequence(pkl, split, root)
    if seq.image_size is None:
        raise DatasetError(f"{seq.path}: no images found at imageFiles/{seq.name}/image_00000.jpg")
    _check_frames(seq, cfg)
    size = tuple(cfg.output.size) if cfg.output.size else seq.image_size
    K = Intrinsics.from_matrix(seq.intrinsics, *seq.image_size).scaled(*size)
    n = seq.num_frames if cfg.max_frames is None else min(seq.num_frames, cfg.max_frames)
    if seq.joints_world is not None:  # before a body is fitted to them
        for p in range(seq.num_subjects):
            _check_skeleton(seq, p, seq.joints_world[p][:n])
    bodies = [_pose(body, seq, p, n) for p in range(seq.num_subjects)]
    if seq.joints_world is None:
        for p in range(seq.num_subjects):
            _check_skeleton(seq, p, bodies[p].joints)
    between = [_pose_between(cfg, body, seq, p, n, bodies[p]) for p in range(seq.num_subjects)]
    tracks = [CameraTrack(*interpolate_gaps(seq.cam_poses[:n], seq.campose_valid[p][:n], cfg.camera.max_gap_frames))
              for p in range(seq.num_subjects)]
    ctx = SequenceContext(seq, K, n, bodies, between, tracks, [], [body.root_rest(seq.betas[p], seq.genders[p]) for p in range(seq.num_subjects)], seq.fps,
                          body.name)
    ctx.fast = [_too_fast(cfg, ctx, p) for p in range(seq.num_subjects)]
    return ctx


def _check_skeleton(seq: Pw3dSequence, p: int, joints: np.ndarray) -> None:
    problem = skeleton_problem(joints)
    if problem is not None:
        raise DatasetError(f"{seq.path}: sequence {seq.name} subject {p}: its joints are not a plausible person ({problem}); "
                           "check jointPositions and the poses")


def _check_frames(seq: Pw3dSequence, cfg: BlanketGenConfig) -> None:
    """The image folder must hold a frame for every pose, before any work starts."""
    n = seq.num_frames if cfg.max_frames is None else min(seq.num_frames, cfg.max_frames)
    missing = [f for f in range(n) if not seq.image_path(f).exists()]
    if missing:
        raise DatasetError(f"{seq.path}: {len(missing)} of {n} frames have no image in {seq.image_dir} "
                           f"(first missing: {seq.image_path(missing[0]).name}); the pickle and the image folder disagree")


def load_frame(seq: Pw3dSequence, frame: int, size: tuple[int, int]) -> np.ndarray:
    path = seq.image_path(frame)
    try:
        with Image.open(path) as src:
            im = src.convert("RGB")
            if im.size != size:
                im = im.resize(size, Image.Resampling.LANCZOS)
            return np.asarray(im)
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing frame {frame} of sequence {seq.name}") from None
    except IMAGE_ERRORS as err:
        raise DatasetError(f"{path}: unreadable frame {frame} of sequence {seq.name} ({type(err).__name__}: {err})") from None


def _hand(seq: Pw3dSequence) -> str | None:
    """A synthetic sequence's hand position (``blanketgen_scene["hand"]``, body.hands), or None."""
    hand = seq.extra.get("hand")
    try:
        check_hand(hand)
    except ValueError as err:
        raise DatasetError(f"{seq.path}: blanketgen_scene {err}") from None
    return hand


def _pose(body: BodyModel, seq: Pw3dSequence, p: int, n: int) -> PosedBodies:
    joints = seq.joints_world[p][:n] if seq.joints_world is not None else None
    posed = body.pose(seq.poses[p][:n], seq.betas[p], seq.trans[p][:n], seq.genders[p], joints_world=joints, hand=_hand(seq))
    if seq.joints_world is not None and body.name != "smpl":
        posed.joints = seq.joints_world[p][:n]  # the dataset's own joints are the ground truth
    return posed


def _pose_between(cfg: BlanketGenConfig, body: BodyModel, seq: Pw3dSequence, p: int, n: int, posed: PosedBodies) -> PosedBodies | None:
    """The body half a frame before each video frame, from 3DPW's 60 Hz poses.

    ``img_frame_ids`` maps each image to its 60 Hz sample; the sample before it is the
    in-between pose. Its pelvis is trans_60Hz plus the subject's own trans -> pelvis
    offset (SMPL's J0, read off the 30 Hz data), and anny is sized by the same joints.
    """
    if not cfg.schedule.use_60hz or seq.poses_60hz is None or seq.trans_60hz is None or seq.img_frame_ids is None:
        return None
    ids = np.asarray(seq.img_frame_ids[:n])
    m = len(seq.poses_60hz[p])
    if len(ids) < n or ids.min() < 0 or ids.max() >= m:
        log.warning("%s: img_frame_ids do not index poses_60Hz (%d samples); simulating at 30 Hz", seq.path, m)
        return None
    j = np.maximum(ids - 1, 0)
    j0 = np.mean(posed.joints[:, 0] - seq.trans[p][:n], axis=0)
    root = seq.trans_60hz[p][j] + j0
    # The in-between joints: the subject's own skeleton (read off the 30 Hz poses and the
    # sequence's joints) posed at 60 Hz, so the body is fitted to the same skeleton at both
    # rates. Without jointPositions both rates take the body's default skeleton.
    joints = None
    if seq.joints_world is not None:
        skeleton = rest_skeleton(seq.poses[p][:n], seq.joints_world[p][:n])
        joints = forward_kinematics(seq.poses_60hz[p][j], root - skeleton[0], skeleton)
    return body.pose(seq.poses_60hz[p][j], seq.betas[p], seq.trans_60hz[p][j], seq.genders[p], root_world=root,
                     joints_world=joints, hand=_hand(seq))


def collider_samples(body: PosedBodies, between: PosedBodies | None, frames: np.ndarray, root: np.ndarray, root_mid: np.ndarray) -> np.ndarray:
    """(T * s, V, 3) pinned collider samples: [between, at frame] per frame (s = 2), or
    the frames alone (s = 1). The segment's first frame has no earlier motion to show."""
    at = body.vertices[frames] - root[:, None].astype(np.float32)
    if between is None:
        return at
    mid = between.vertices[frames] - root_mid[:, None].astype(np.float32)
    mid[0] = at[0]
    return np.stack([mid, at], axis=1).reshape(-1, *at.shape[1:])


def _too_fast(cfg: BlanketGenConfig, ctx: SequenceContext, p: int) -> np.ndarray:
    """Frames into which subject p (pinned) moves faster than the colliders' shell allows.

    The limit follows from the settings (simulate.quality.collider_speed_limit): 6.75 m/s
    at 30 Hz with the defaults, twice that with 60 Hz samples.
    """
    sub = ctx.substeps
    bodies, mid = ctx.bodies, ctx.between_samples()[p]
    frames = np.arange(len(bodies[p].vertices))
    root = bodies[p].joints[:, 0]
    root_mid = mid.joints[:, 0] if mid is not None else root
    samples = collider_samples(bodies[p], mid, frames, root, root_mid)
    rate = ctx.fps * sub
    speed = max_body_speed(samples, 1.0 / rate).reshape(-1, sub).max(axis=1)
    c = cfg.cloth
    return speed > collider_speed_limit(c.collider_thickness_m, c.blender.collision_quality, rate)
