"""HybrIK's 3DPW annotation json, written so ``hybrik/datasets/pw3d.py`` reads it unchanged.

Per image: id, file_name, sequence, width, height, cam_param{focal, princpt}; the image is
``ROOT/imageFiles/<sequence>/<file_name>``. Per annotation: id, image_id, bbox [x, y, w, h],
smpl_param{shape[10], pose[72] (global orientation in the camera frame), trans[3] (camera
frame, SMPL's root-joint convention), gender}, h36m_joints (17x3), smpl_joint_cam (24x3),
smpl_joint_img (24x3: u px, v px, camera depth m); all metres, camera frame. Extra keys
(source_sequence, source_frame, person_id, video) are ignored by HybrIK.
NB: HybrIK caches ``json/<name>.json.pt`` and then ignores the json: delete that cache
after re-generating.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from blanketgen.atomic import write_json_atomic  # noqa: F401 - re-exported for writers
from blanketgen.body.joints import h36m_from_smpl
from blanketgen.camera import Intrinsics, project, smpl_to_camera, world_to_camera


@dataclass
class FrameGroundTruth:
    """One subject in one generated frame, in the original (not pinned) world."""

    person_id: int
    pose: np.ndarray  # (72,) world-frame SMPL pose
    betas: np.ndarray  # (10,)
    trans: np.ndarray  # (3,)
    gender: str
    joints_world: np.ndarray  # (24, 3)
    root_rest: np.ndarray  # (3,) J0 for the trans convention
    vertices_world: np.ndarray | None = None  # for the bbox
    h36m_world: np.ndarray | None = None  # exact H36M joints when a regressor exists
    extra: dict = field(default_factory=dict)  # more keys for the annotation (HybrIK ignores them)


@dataclass
class HybrikJson:
    """Accumulates images and annotations of one split, then writes them atomically."""

    images: list[dict] = field(default_factory=list)
    annotations: list[dict] = field(default_factory=list)

    def add_record(self, image: dict, annotations: list[dict]) -> int:
        """A frame whose image entry and annotations were built elsewhere (by a worker):
        ids are given here, in the order frames are added."""
        image_id = len(self.images)
        self.images.append({"id": image_id, **{k: v for k, v in image.items() if k != "id"}})
        for a in annotations:
            self.annotations.append({**a, "id": len(self.annotations), "image_id": image_id})
        return image_id

    def to_dict(self) -> dict:
        return {"images": self.images, "annotations": self.annotations, "categories": [{"id": 1, "name": "person"}]}

    def write(self, path: Path) -> Path:
        write_json_atomic(path, self.to_dict())
        return path


def image_entry(file_name: str, sequence: str, K: Intrinsics, **extra: object) -> dict:
    """One image of the json, without its id (given when the json is assembled)."""
    return {"file_name": file_name, "sequence": sequence, "width": K.width, "height": K.height,
            "cam_param": {"focal": [K.fx, K.fy], "princpt": [K.cx, K.cy]}, **extra}


def bbox_xywh(points_px: np.ndarray, width: int, height: int, pad: float = 0.0) -> list[float]:
    """Tight box around projected points, clipped to the image."""
    lo = np.clip(points_px.min(0) - pad, 0, [width, height])
    hi = np.clip(points_px.max(0) + pad, 0, [width, height])
    return [float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])]


def annotation(ann_id: int, image_id: int, K: Intrinsics, extrinsic: np.ndarray, s: FrameGroundTruth) -> dict:
    j_cam = world_to_camera(s.joints_world, extrinsic)
    j_img = np.concatenate([project(j_cam, K), j_cam[:, 2:3]], axis=1)
    h36m = world_to_camera(s.h36m_world, extrinsic) if s.h36m_world is not None else h36m_from_smpl(j_cam)
    orient, trans_cam = smpl_to_camera(s.pose[:3], s.trans, s.root_rest, extrinsic)
    pose_cam = np.concatenate([orient, s.pose[3:]])
    pts = project(world_to_camera(s.vertices_world, extrinsic), K) if s.vertices_world is not None else j_img[:, :2]
    bbox = bbox_xywh(pts, K.width, K.height)
    return {
        "id": ann_id, "image_id": image_id, "category_id": 1, "iscrowd": 0,
        "bbox": bbox, "area": bbox[2] * bbox[3], "person_id": int(s.person_id),
        "smpl_param": {"shape": [float(b) for b in s.betas[:10]], "pose": pose_cam.tolist(), "trans": trans_cam.tolist(), "gender": s.gender},
        "h36m_joints": h36m.tolist(), "smpl_joint_cam": j_cam.tolist(), "smpl_joint_img": j_img.tolist(),
        **s.extra,
    }
