"""The body-model interface: SMPL parameters in, posed meshes and SMPL joints out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class PosedBodies:
    """Per-frame meshes of one subject, in the dataset's world frame.

    vertices (N, V, 3) float32, faces (F, 3) int32, joints (N, 24, 3) float64 in SMPL order.
    """

    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    h36m: np.ndarray | None = None  # (N, 17, 3) from a vertex regressor, when the model has one
    face: np.ndarray | None = None  # (N, 5, 3) COCO nose, eyes, ears on the mesh's skin
    face_parts: np.ndarray | None = None  # (F,) the SMPL joint whose part each triangle belongs to


def face_parts_from_weights(faces: np.ndarray, vertex_part_weights: np.ndarray) -> np.ndarray:
    """(F, 3) faces, (V, 24) skinning weights per SMPL part -> (F,) dominant part per face."""
    w = np.asarray(vertex_part_weights, dtype=np.float64)[np.asarray(faces)].sum(axis=1)
    return np.argmax(w, axis=1).astype(np.int16)


class BodyModel(Protocol):
    name: str

    def pose(
        self,
        poses: np.ndarray,
        betas: np.ndarray,
        trans: np.ndarray,
        gender: str = "neutral",
        root_world: np.ndarray | None = None,
        joints_world: np.ndarray | None = None,
        hand: str | None = None,
    ) -> PosedBodies:
        """poses (N, 72) axis-angle, betas (10,), trans (N, 3). A model that cannot read
        betas (anny) uses the dataset's joint positions instead: root_world (N, 3) places
        the pelvis, joints_world (N, 24, 3) sizes the body. SMPL ignores both. ``hand``
        names a hand position (body.hands) for a model with finger bones; SMPL, whose
        joints end at the hand, ignores it, as it leaves the 24 joints unchanged."""
        ...

    def root_rest(self, betas: np.ndarray, gender: str = "neutral") -> np.ndarray:
        """J0, the rest-pose pelvis (3,): SMPL rotates about it (camera.smpl_to_camera)."""
        ...
