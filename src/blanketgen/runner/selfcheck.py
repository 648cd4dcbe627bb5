"""The product checks itself on the user's own data, before anything is simulated.

3DPW's ``poses2d`` are OpenPose detections in the original images ((3, 18) per frame: x,
y, confidence, COCO-18 order). Our projected ground-truth joints must land on them: a
wrong camera convention, a mirrored body model or an off-by-one frame index would
otherwise corrupt the whole dataset silently. Per sequence and subject, the median pixel
distance over the confident detections of the joints both have goes into report.json;
above ``qc.max_pose2d_offset_px`` (given at a 1920 px longer image side, scaled to the
sequence's images) the run stops, naming the sequence.
"""

from __future__ import annotations

import numpy as np

from blanketgen.body.joints import OPENPOSE18_FROM_SMPL
from blanketgen.camera import Intrinsics, project, world_to_camera
from blanketgen.config import QcConfig
from blanketgen.datasets.pw3d import DatasetError
from blanketgen.runner.context import SequenceContext

MIN_CONFIDENCE = 0.3  # OpenPose scores below this are guesses
REFERENCE_SIDE_PX = 1920.0


def pose2d_offset_px(ctx: SequenceContext, p: int) -> float | None:
    """Median distance (original-image pixels) between subject p's projected joints and its
    confident detections in frames with a valid camera; None without detections."""
    seq, subject = ctx.seq, ctx.seq.subjects[p]
    if subject.poses2d is None or seq.image_size is None:
        return None
    n = ctx.n
    det = np.asarray(subject.poses2d[:n], dtype=np.float64)
    valid = np.asarray(subject.valid[:n], dtype=bool)
    ops = [k for k, j in enumerate(OPENPOSE18_FROM_SMPL) if j >= 0]
    smpl = [OPENPOSE18_FROM_SMPL[k] for k in ops]
    dists = []
    for f in np.where(valid)[0]:
        cam = world_to_camera(ctx.bodies[p].joints[f][smpl], seq.cameras.extrinsics[f])
        uv = project(
            cam, Intrinsics.from_matrix(seq.cameras.K[f], *seq.image_size)
        )  # poses2d are in the original images
        seen = (det[f, 2, ops] >= MIN_CONFIDENCE) & (cam[:, 2] > 0)
        dists.extend(np.linalg.norm(uv[seen] - det[f, :2, ops][seen], axis=1))
    return round(float(np.median(dists)), 2) if dists else None


def limit_px(qc: QcConfig, image_size: tuple[int, int]) -> float:
    return qc.max_pose2d_offset_px * max(image_size) / REFERENCE_SIDE_PX


def check_sequence(ctx: SequenceContext, qc: QcConfig) -> list[float | None]:
    """Every subject's offset; a DatasetError naming the sequence when one is too large."""
    offsets = [pose2d_offset_px(ctx, p) for p in range(ctx.seq.num_subjects)]
    assert ctx.seq.image_size is not None
    limit = limit_px(qc, ctx.seq.image_size)
    for p, off in enumerate(offsets):
        if off is not None and off > limit:
            raise DatasetError(
                f"{ctx.seq.path}: sequence {ctx.seq.name} subject {p}: our projected ground-truth joints lie a median "
                f"{off:.1f} px from the sequence's poses2d (limit {limit:.1f} px at {max(ctx.seq.image_size)} px, "
                "qc.max_pose2d_offset_px): a camera, frame or body-model convention does not match; nothing was simulated"
            )
    return offsets
