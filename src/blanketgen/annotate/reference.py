"""HybrIK's own 3DPW annotations as the reference for ours (``augment --reference-json``).

HybrIK's jsons (I2L-MeshNet's 3DPW parse plus HybrIK's joint fields) are what published
numbers are computed against. With them, each of our annotations copies the reference
annotation of its source frame and person, so a model trained or evaluated on the
augmented set sees exactly the ground truth of the original. A reference annotation is
matched to one of the sequence's subjects by its camera-frame joints, not by order.
Image-space values (``smpl_joint_img``, ``bbox``, the camera) are rescaled to the output
size.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from blanketgen.annotate.people import FormatError, read_coco_like

# What is copied from the reference annotation (our label fields are added to it).
COPIED = ("bbox", "smpl_param", "h36m_joints", "smpl_joint_cam", "smpl_joint_img", "fitted_3d_pose")
MATCH_MAX_M = 0.25  # mean joint distance above which a reference person is nobody of ours
AMBIGUOUS_RATIO = 1.5  # the second-nearest subject this close to the nearest: no decision
_FRAME = re.compile(r"image_(\d+)\.jpg$")


class ReferenceError(ValueError):
    """A reference json that cannot be used; names the file, the sequence and the frame."""


@dataclass(frozen=True)
class ReferenceFrame:
    image: dict
    annotations: list[dict]
    source: str


def reference_file(path: Path, split: str, splits: tuple[str, ...]) -> Path:
    """One file (one split augmented), or the folder's file named by the split."""
    path = Path(path)
    if path.is_file():
        if len(splits) > 1:
            raise ReferenceError(
                f"--reference-json {path} is one file, but {len(splits)} splits are augmented "
                f"({', '.join(splits)}); give HybrIK's json folder (3DPW_<split>*.json)"
            )
        return path
    found = sorted(p for p in path.glob("*.json") if re.search(rf"(^|_){split}(_|\.|$)", p.name.lower()))
    if len(found) != 1:
        raise ReferenceError(
            f"--reference-json {path}: expected one json for split '{split}' (like 3DPW_{split}_new.json), "
            f"found {', '.join(p.name for p in found) or 'none'}"
        )
    return found[0]


@lru_cache(maxsize=4)
def load_reference(path: Path) -> dict[tuple[str, int], ReferenceFrame]:
    """(sequence, frame) -> the reference image and its annotations."""
    try:
        data = read_coco_like(path, "HybrIK 3DPW")
    except FormatError as err:
        raise ReferenceError(str(err)) from None
    frames: dict[tuple[str, int], ReferenceFrame] = {}
    images: dict[object, tuple[str, int]] = {}
    for im in data["images"]:
        m = _FRAME.search(str(im.get("file_name", "")))
        if m is None or "sequence" not in im:
            raise ReferenceError(f"{path}: image {im.get('id')} has no sequence or no image_XXXXX.jpg file name")
        key = (str(im["sequence"]).split("/")[-1], int(m.group(1)))
        images[im["id"]] = key
        frames[key] = ReferenceFrame(im, [], str(path))
    for a in data["annotations"]:
        if a.get("image_id") not in images:
            raise ReferenceError(
                f"{path}: annotation {a.get('id')} points at image {a.get('image_id')}, which is not listed"
            )
        key = images[a["image_id"]]
        missing = [k for k in ("smpl_joint_cam",) if k not in a]
        if missing:
            raise ReferenceError(f"{path}: annotation {a.get('id')} has no {', '.join(missing)}")
        frames[key].annotations.append(a)
    return frames


def match_people(ref: ReferenceFrame, joints_cam: dict[int, np.ndarray], where: str) -> dict[int, dict]:
    """Each reference annotation to the subject whose camera-frame joints (24, 3) are
    nearest (mean distance); an annotation near nobody is left out, one near two is an error."""
    out: dict[int, dict] = {}
    for a in ref.annotations:
        j = np.asarray(a["smpl_joint_cam"], dtype=np.float64).reshape(24, 3)
        dist = sorted((float(np.linalg.norm(j - ours, axis=1).mean()), q) for q, ours in joints_cam.items())
        if not dist or dist[0][0] > MATCH_MAX_M:
            continue
        if len(dist) > 1 and dist[1][0] < AMBIGUOUS_RATIO * dist[0][0] and dist[1][0] < MATCH_MAX_M:
            raise ReferenceError(
                f"{ref.source}: {where}: reference annotation {a.get('id')} is {dist[0][0] * 1000:.0f} mm from "
                f"subject {dist[0][1]} and {dist[1][0] * 1000:.0f} mm from subject {dist[1][1]}: ambiguous"
            )
        if dist[0][1] in out:
            raise ReferenceError(f"{ref.source}: {where}: two reference annotations match subject {dist[0][1]}")
        out[dist[0][1]] = a
    return out


def rescaled(ann: dict, ref_image: dict, width: int, height: int) -> dict:
    """The reference annotation's fields at our output size (pixels scale about pixel edges,
    as camera.Intrinsics.scaled does; depths and camera-frame joints do not change)."""
    sx, sy = width / float(ref_image["width"]), height / float(ref_image["height"])
    out = {k: ann[k] for k in COPIED if k in ann}
    if "smpl_joint_img" in out:
        img = np.asarray(out["smpl_joint_img"], dtype=np.float64).reshape(-1, 3).copy()
        img[:, 0], img[:, 1] = (img[:, 0] + 0.5) * sx - 0.5, (img[:, 1] + 0.5) * sy - 0.5
        out["smpl_joint_img"] = img.tolist()
    if "bbox" in out:
        x, y, w, h = (float(v) for v in out["bbox"])
        out["bbox"] = [x * sx, y * sy, w * sx, h * sy]
    return out


def rescaled_camera(ref_image: dict, width: int, height: int) -> dict:
    cam = ref_image["cam_param"]
    sx, sy = width / float(ref_image["width"]), height / float(ref_image["height"])
    (fx, fy), (cx, cy) = cam["focal"], cam["princpt"]
    return {"focal": [fx * sx, fy * sy], "princpt": [(cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5]}
