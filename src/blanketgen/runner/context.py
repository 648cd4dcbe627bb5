"""Everything about one sequence that every task of it needs: posed bodies, camera tracks,
frames too fast to simulate. Built the same way (deterministically) by the driver, which
plans the tasks, and by each worker, which runs them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from blanketgen.body.base import BodyModel, PosedBodies
from blanketgen.body.checks import skeleton_problem
from blanketgen.body.hands import check_hand
from blanketgen.body.skeleton import forward_kinematics, rest_skeleton
from blanketgen.body.smplx_model import smpl_pose
from blanketgen.camera import Intrinsics
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.fit3d import group_of, read_recording, read_views, recording_files, recording_of
from blanketgen.datasets.pw3d import DatasetError, read_sequence
from blanketgen.datasets.sequence import Sequence, Subject
from blanketgen.datasets.sequence_file import SUFFIX as SEQUENCE_SUFFIX
from blanketgen.datasets.sequence_file import read_sequence_file
from blanketgen.lens import LensWarp
from blanketgen.runner.views import CameraTrack, View, camera_view
from blanketgen.simulate.quality import collider_speed_limit, max_body_speed

log = logging.getLogger(__name__)


@dataclass
class SequenceContext:
    seq: Sequence
    K: Intrinsics  # at the output size
    n: int  # frames used (max_frames applied)
    bodies: list[PosedBodies]
    between: list[PosedBodies | None]  # half a frame earlier, from the 60 Hz poses
    tracks: list[CameraTrack]
    fast: list[np.ndarray]  # (n,) frames each subject moves into too fast for the cloth
    root_rest: list[np.ndarray]

    fps: float = 30.0  # the input's video frame rate
    body_model: str = "anny"  # the body model's name (BodyModel.name)
    # The frames' lens, when it distorts: the pinhole render is warped through it
    # (lens.LensWarp); None for a pinhole.
    lens: LensWarp | None = None
    # Every camera the scene is rendered by, the first the sequence's own (seq, K, lens and
    # tracks above are its); more for a Fit3D subject-action simulated once for its cameras.
    views: list[View] = field(default_factory=list)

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
    return list(zip(np.where(d == 1)[0].tolist(), np.where(d == -1)[0].tolist(), strict=True))


def read_input(path: Path, split: str, root: Path) -> Sequence:
    """The sequence in ``path``: a BlanketGen sequence file (datasets.sequence_file), a Fit3D
    recording named by its camera json (datasets.fit3d.recording_of) or a 3DPW pickle whose
    images are under ``root``."""
    if Path(path).suffix == SEQUENCE_SUFFIX:
        return read_sequence_file(path, split)
    if recording_of(path) is not None or group_of(path) is not None:
        return read_recording(path)
    return read_sequence(path, split, root)


def input_files(path: Path) -> list[Path]:
    """The files whose bytes make the sequence at ``path`` (a changed one is redone on resume):
    the file itself, or a Fit3D recording's jsons."""
    fit3d = recording_of(path) is not None or group_of(path) is not None
    return recording_files(path) if fit3d else [Path(path)]


def build_context(cfg: BlanketGenConfig, body: BodyModel, pkl: Path, split: str, root: Path) -> SequenceContext:
    """The context of the sequence at ``pkl`` (read_input), or of a Fit3D subject-action with
    its cameras (datasets.fit3d.group_path): one scene, a view per camera."""
    seqs = read_views(pkl) if group_of(pkl) is not None else [read_input(pkl, split, root)]
    seq = seqs[0]
    n = seq.num_frames if cfg.max_frames is None else min(seq.num_frames, cfg.max_frames)
    views = [camera_view(s, cfg, n) for s in seqs]
    for p, subject in enumerate(seq.subjects):  # before a body is fitted to them
        own = smpl_joints(subject)
        if own is not None:
            _check_skeleton(seq, p, own[:n])
    _check_body_model(seq, body)
    bodies = [_pose(body, seq, p, n) for p in range(seq.num_subjects)]
    for p, subject in enumerate(seq.subjects):
        if smpl_joints(subject) is None:
            _check_skeleton(seq, p, bodies[p].joints)
    between = [_pose_between(cfg, body, seq, p, n, bodies[p]) for p in range(seq.num_subjects)]
    first = views[0]
    ctx = SequenceContext(
        seq,
        first.K,
        n,
        bodies,
        between,
        first.tracks,
        [],
        [body.root_rest(sb.betas, sb.gender) for sb in seq.subjects],
        seq.fps,
        body.name,
        first.lens,
        views,
    )
    ctx.fast = [_too_fast(cfg, ctx, p) for p in range(seq.num_subjects)]
    return ctx


def _check_skeleton(seq: Sequence, p: int, joints: np.ndarray) -> None:
    problem = skeleton_problem(joints)
    if problem is not None:
        raise DatasetError(
            f"{seq.path}: sequence {seq.name} subject {p}: its joints are not a plausible person ({problem}); "
            "check jointPositions and the poses"
        )


def smpl_joints(subject: Subject) -> np.ndarray | None:
    """The subject's own joints when they are SMPL's 24 (3DPW's jointPositions), which size
    and place the body; another model's (Fit3D's joints3d_25) are ground truth only."""
    return subject.joints_world if subject.model == "smpl" else None


def smpl_poses(subject: Subject) -> np.ndarray:
    """(N, 72) the subject's poses as SMPL's: SMPL-X's first 22 joints (body.smplx_model)."""
    return smpl_pose(subject.poses) if subject.model == "smplx" else np.asarray(subject.poses)


def _check_body_model(seq: Sequence, body: BodyModel) -> None:
    """SMPL-X poses only SMPL-X parameters, SMPL only SMPL's; anny takes either."""
    for p, subject in enumerate(seq.subjects):
        if body.name in ("smpl", "smplx") and subject.model != body.name:
            raise DatasetError(
                f"{seq.path}: subject {p} is a {subject.model} body; --body-model {body.name} poses "
                f"{body.name} parameters only (use --body-model anny or {subject.model})"
            )


def _hand(seq: Sequence) -> str | None:
    """A synthetic sequence's hand position (its scene's ``hand``, body.hands), or None."""
    hand = seq.scene.hand if seq.scene is not None else None
    try:
        check_hand(hand)
    except ValueError as err:
        raise DatasetError(f"{seq.path}: blanketgen_scene {err}") from None
    return hand


def _pose(body: BodyModel, seq: Sequence, p: int, n: int) -> PosedBodies:
    """Subject p's bodies over the first n frames: a model of its own kind takes its
    parameters as they are; anny takes them as SMPL's (SMPL-X's first 22 joints), placed at
    the dataset's root (Subject.root_world) where it gives one."""
    sb = seq.subjects[p]
    own = smpl_joints(sb)
    joints = own[:n] if own is not None else None
    if body.name == sb.model:
        posed = body.pose(sb.poses[:n], sb.betas, sb.trans[:n], sb.gender, joints_world=joints, hand=_hand(seq))
    else:
        root = sb.root_world[:n] if sb.root_world is not None else None
        posed = body.pose(
            smpl_poses(sb)[:n], sb.betas, sb.trans[:n], sb.gender, root_world=root, joints_world=joints, hand=_hand(seq)
        )
    if joints is not None and body.name != "smpl":
        posed.joints = joints  # the dataset's own joints are the ground truth
    return posed


def _pose_between(
    cfg: BlanketGenConfig, body: BodyModel, seq: Sequence, p: int, n: int, posed: PosedBodies
) -> PosedBodies | None:
    """The body half a frame before each video frame, from 3DPW's 60 Hz poses.

    ``img_frame_ids`` maps each image to its 60 Hz sample; the sample before it is the
    in-between pose. Its pelvis is trans_60Hz plus the subject's own trans -> pelvis
    offset (SMPL's J0, read off the 30 Hz data), and anny is sized by the same joints.
    """
    sb = seq.subjects[p]
    if (
        sb.model != "smpl"
        or not cfg.schedule.use_60hz
        or sb.poses_60hz is None
        or sb.trans_60hz is None
        or seq.frame_60hz is None
    ):
        return None
    ids = np.asarray(seq.frame_60hz[:n])
    m = len(sb.poses_60hz)
    if len(ids) < n or ids.min() < 0 or ids.max() >= m:
        log.warning("%s: img_frame_ids do not index poses_60Hz (%d samples); simulating at 30 Hz", seq.path, m)
        return None
    j = np.maximum(ids - 1, 0)
    j0 = np.mean(posed.joints[:, 0] - sb.trans[:n], axis=0)
    root = sb.trans_60hz[j] + j0
    # The in-between joints: the subject's own skeleton (read off the 30 Hz poses and the
    # sequence's joints) posed at 60 Hz, so the body is fitted to the same skeleton at both
    # rates. Without jointPositions both rates take the body's default skeleton.
    joints = None
    if sb.joints_world is not None:
        skeleton = rest_skeleton(sb.poses[:n], sb.joints_world[:n])
        joints = forward_kinematics(sb.poses_60hz[j], root - skeleton[0], skeleton)
    return body.pose(
        sb.poses_60hz[j], sb.betas, sb.trans_60hz[j], sb.gender, root_world=root, joints_world=joints, hand=_hand(seq)
    )


def collider_samples(
    body: PosedBodies, between: PosedBodies | None, frames: np.ndarray, root: np.ndarray, root_mid: np.ndarray
) -> np.ndarray:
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

    The limit is cloth.collider_thickness_m x qc.collision_steps x the body sample rate
    (simulate.quality.collider_speed_limit): 6.75 m/s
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
    return speed > collider_speed_limit(c.collider_thickness_m, cfg.qc.collision_steps, rate)
