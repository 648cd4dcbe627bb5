"""HybrIK's 3DPW annotation json, written so ``hybrik/datasets/pw3d.py`` reads it unchanged.

Per image: id, file_name, sequence, width, height, cam_param{focal, princpt}; the image is
``ROOT/imageFiles/<sequence>/<file_name>``. Per annotation: id, image_id, bbox [x, y, w, h],
smpl_param{shape[10], pose[72] (global orientation in the camera frame), trans[3] (camera
frame, SMPL's root-joint convention), gender}, h36m_joints (17x3), smpl_joint_cam (24x3),
smpl_joint_img (24x3: u px, v px, camera depth m); all metres, camera frame. Our label
fields (``label_fields``), the dataset's own joints (``dataset_joints_cam`` J x 3 m and
``dataset_joints_img`` J x 2 px, the lens distortion applied) and extras (source_sequence,
source_frame, person_id, video) are ignored by HybrIK.
NB: HybrIK caches ``json/<name>.json.pt`` and then ignores the json: delete that cache
after re-generating.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from blanketgen.annotate.labels import SubjectLabels
from blanketgen.annotate.people import FormatError, LabelledPerson, coverage_value, each_annotation, read_coco_like
from blanketgen.atomic import write_json_atomic
from blanketgen.body.joints import SMPL24, h36m_from_smpl
from blanketgen.camera import Intrinsics, project_distorted, smpl_to_camera, world_to_camera

# Our per-annotation label fields (24 SMPL joints each), in the order they are written.
VISIBILITY, HIDDEN_BY_BLANKET, HIDDEN_BY_BODY, IN_IMAGE, COVERAGE = (
    "smpl_joint_visibility",
    "smpl_joint_hidden_by_blanket",
    "smpl_joint_hidden_by_body",
    "smpl_joint_in_image",
    "blanket_coverage",
)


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
    dataset_joints_world: np.ndarray | None = None  # (J, 3) the dataset's own joints; None: joints_world


@dataclass(frozen=True)
class CameraGroundTruth:
    """The same subject in the camera frame: what both jsons are written from."""

    person_id: int
    joints_cam: np.ndarray  # (24, 3) m
    joints_img: np.ndarray  # (24, 3) u px, v px, depth m
    h36m_cam: np.ndarray  # (17, 3) m
    pose_cam: np.ndarray  # (72,)
    trans_cam: np.ndarray  # (3,)
    betas: np.ndarray
    gender: str
    bbox: list[float]  # x, y, w, h of the whole projected body
    dataset_joints_cam: np.ndarray  # (J, 3) m, the dataset's own joints
    dataset_joints_img: np.ndarray  # (J, 2) px, through the lens (its distortion applied)


def bbox_xywh(points_px: np.ndarray, width: int, height: int, pad: float = 0.0) -> list[float]:
    """Tight box around projected points, clipped to the image."""
    lo = np.clip(points_px.min(0) - pad, 0, [width, height])
    hi = np.clip(points_px.max(0) + pad, 0, [width, height])
    return [float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])]


def to_camera(
    K: Intrinsics, extrinsic: np.ndarray, s: FrameGroundTruth, dist: np.ndarray | None = None
) -> CameraGroundTruth:
    """``dist``: the lens's OpenCV distortion (5, 8 or 12 coefficients; None: a pinhole):
    every pixel position (the joints', the box's) is where the lens puts it in the frame."""
    j_cam = world_to_camera(s.joints_world, extrinsic)
    d_cam = world_to_camera(s.joints_world if s.dataset_joints_world is None else s.dataset_joints_world, extrinsic)
    j_img = np.concatenate([project_distorted(j_cam, K, dist), j_cam[:, 2:3]], axis=1)
    h36m = world_to_camera(s.h36m_world, extrinsic) if s.h36m_world is not None else h36m_from_smpl(j_cam)
    orient, trans_cam = smpl_to_camera(s.pose[:3], s.trans, s.root_rest, extrinsic)
    pts = (
        project_distorted(world_to_camera(s.vertices_world, extrinsic), K, dist)
        if s.vertices_world is not None
        else j_img[:, :2]
    )
    return CameraGroundTruth(
        s.person_id,
        j_cam,
        j_img,
        h36m,
        np.concatenate([orient, s.pose[3:]]),
        trans_cam,
        s.betas,
        s.gender,
        bbox_xywh(pts, K.width, K.height),
        d_cam,
        project_distorted(d_cam, K, dist),
    )


def dataset_joints(gt: CameraGroundTruth) -> dict:
    """The dataset's own joints, as both jsons carry them."""
    return {"dataset_joints_cam": gt.dataset_joints_cam.tolist(), "dataset_joints_img": gt.dataset_joints_img.tolist()}


def label_fields(lab: SubjectLabels) -> dict:
    """Our label fields of one annotation, from the labels of its 24 SMPL joints."""
    return {
        VISIBILITY: lab.v[:24].tolist(),
        HIDDEN_BY_BLANKET: lab.hidden_by_blanket[:24].astype(int).tolist(),
        HIDDEN_BY_BODY: lab.hidden_by_body[:24].astype(int).tolist(),
        IN_IMAGE: lab.in_image[:24].astype(int).tolist(),
        COVERAGE: None if np.isnan(lab.coverage) else round(lab.coverage, 4),
    }


def annotation(gt: CameraGroundTruth, labels: SubjectLabels | None = None) -> dict:
    """One annotation without its ids (given when the json is assembled)."""
    bbox = gt.bbox
    return {
        "id": -1,
        "image_id": -1,
        "category_id": 1,
        "iscrowd": 0,
        "bbox": bbox,
        "area": bbox[2] * bbox[3],
        "person_id": int(gt.person_id),
        "smpl_param": {
            "shape": [float(b) for b in gt.betas[:10]],
            "pose": gt.pose_cam.tolist(),
            "trans": gt.trans_cam.tolist(),
            "gender": gt.gender,
        },
        "h36m_joints": gt.h36m_cam.tolist(),
        "smpl_joint_cam": gt.joints_cam.tolist(),
        "smpl_joint_img": gt.joints_img.tolist(),
        **dataset_joints(gt),
        **(label_fields(labels) if labels is not None else {}),
    }


def image_entry(file_name: str, sequence: str, K: Intrinsics, **extra: object) -> dict:
    """One image of the json, without its id (given when the json is assembled)."""
    return {
        "file_name": file_name,
        "sequence": sequence,
        "width": K.width,
        "height": K.height,
        "cam_param": {"focal": [K.fx, K.fy], "princpt": [K.cx, K.cy]},
        **extra,
    }


@dataclass
class HybrikJson:
    """One split's images and annotations."""

    images: list[dict] = field(default_factory=list)
    annotations: list[dict] = field(default_factory=list)
    # Written as the json's "info": approximated_fields lists the HybrIK fields that some
    # annotations only approximate (compare those with published numbers knowingly).
    info: dict = field(default_factory=dict)

    def add_record(self, image: dict, annotations: list[dict]) -> int:
        """A frame whose image entry and annotations were built by a worker: ids are
        given here, in the order frames are added."""
        image_id = len(self.images)
        self.images.append({"id": image_id, **{k: v for k, v in image.items() if k != "id"}})
        for a in annotations:
            self.annotations.append({**a, "id": len(self.annotations), "image_id": image_id})
        return image_id


def write(path: Path, doc: HybrikJson) -> None:
    write_json_atomic(
        path,
        {
            "info": doc.info,
            "images": doc.images,
            "annotations": doc.annotations,
            "categories": [{"id": 1, "name": "person"}],
        },
    )


def read(path: Path) -> HybrikJson:
    data = read_coco_like(path, "HybrIK 3DPW")
    return HybrikJson(data["images"], data["annotations"], data.get("info", {}))


def people(doc: HybrikJson, path: Path) -> list[LabelledPerson]:
    """Every annotation with its joints and labels (HybrIK's own json, without our label
    fields, reads as every joint visible and coverage unknown)."""
    out: list[LabelledPerson] = []
    for n, k, im, a in each_annotation(doc.images, doc.annotations, path):
        try:
            out.append(
                LabelledPerson(
                    image_id=im["id"],
                    annotation_id=a.get("id", n),
                    person_id=int(a.get("person_id", k)),
                    sequence=im.get("source_sequence") or im.get("sequence", "?"),
                    file_name=f"{im.get('sequence', '')}/{im['file_name']}".lstrip("/"),
                    label_joints=SMPL24,
                    visibility=np.asarray(a.get(VISIBILITY, [2] * 24), dtype=int).reshape(24),
                    hidden_by_blanket=np.asarray(a.get(HIDDEN_BY_BLANKET, [0] * 24), dtype=bool).reshape(24),
                    hidden_by_body=np.asarray(a.get(HIDDEN_BY_BODY, [0] * 24), dtype=bool).reshape(24),
                    coverage=coverage_value(a.get(COVERAGE, im.get(COVERAGE))),
                    bbox=_bbox(a.get("bbox", (0.0, 0.0, 0.0, 0.0))),
                    smpl_joints_cam=np.asarray(a["smpl_joint_cam"], dtype=np.float64).reshape(24, 3),
                    h36m_joints_cam=np.asarray(a["h36m_joints"], dtype=np.float64).reshape(17, 3),
                )
            )
        except (KeyError, ValueError, TypeError) as err:
            raise FormatError(f"{path}: annotation {a.get('id', n)} lacks or mangles a field ({err})") from None
    return out


def _bbox(b: object) -> tuple[float, float, float, float]:
    x, y, w, h = (float(v) for v in b)  # type: ignore[attr-defined]
    return x, y, w, h


def is_hybrik_annotation(ann: dict) -> bool:
    """A HybrIK annotation has camera-frame SMPL joints; a COCO one has keypoints only."""
    return "smpl_joint_cam" in ann or "keypoints" not in ann
