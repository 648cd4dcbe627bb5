"""SMPL-X through the `smplx` package, from model files the user supplies (--body-model smplx
--smpl-dir DIR: ``SMPLX_NEUTRAL.npz`` or ``.pkl``, and ``SMPLX_MALE`` / ``SMPLX_FEMALE``),
and SMPL-X's poses as SMPL's for the bodies that take SMPL's (anny).

SMPL-X's first 22 joints are SMPL's 0-21 (the same tree, the same order); SMPL's two hand
joints (22, 23) have no rotation of their own in SMPL-X, whose fingers hang off the wrists.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from blanketgen.body.base import PosedBodies, face_parts_from_weights

SMPLX_POSE_SIZE = 165  # 55 joints: global orientation, 21 body, jaw, 2 eyes, 2 x 15 fingers
SMPLX_BODY_JOINTS = 22  # SMPL's 0-21
# smplx's joint indices of SMPL's 24: its body joints, then the middle fingers' first joints
# for SMPL's hand joints (22, 23), which lie at the knuckles.
SMPL_JOINTS_OF_SMPLX = (*range(22), 28, 43)
# SMPL-X's mesh vertices of COCO's face keypoints (nose, left eye, right eye, left ear, right
# ear), as in smplx's vertex_ids['smplx'].
COCO_FACE_VERTICES = (9120, 9448, 9929, 6, 616)
_GENDERS = {"m": "male", "male": "male", "f": "female", "female": "female"}


def smpl_pose(poses: np.ndarray) -> np.ndarray:
    """(N, 165) SMPL-X axis-angle poses -> (N, 72) SMPL's: the global orientation and 21 body
    joints as they are, SMPL's hand joints unrotated."""
    p = np.asarray(poses, dtype=np.float64).reshape(len(poses), -1)
    if p.shape[1] != SMPLX_POSE_SIZE:
        raise ValueError(f"SMPL-X poses have {SMPLX_POSE_SIZE} values a frame, got {p.shape[1]}")
    return np.concatenate([p[:, : 3 * SMPLX_BODY_JOINTS], np.zeros((len(p), 6))], axis=1)


def smpl_part_weights(lbs_weights: np.ndarray) -> np.ndarray:
    """(V, 55) SMPL-X skinning weights -> (V, 24) summed into SMPL's parts: the jaw and eyes
    into the head, each hand's fingers into that hand."""
    w = np.asarray(lbs_weights, dtype=np.float64)
    out = np.zeros((len(w), 24))
    out[:, :22] = w[:, :22]
    out[:, 15] += w[:, 22:25].sum(axis=1)
    out[:, 22] = w[:, 25:40].sum(axis=1)
    out[:, 23] = w[:, 40:55].sum(axis=1)
    return out


def find_smplx_file(folder: Path, gender: str) -> Path | None:
    for ext in ("npz", "pkl"):
        path = folder / f"SMPLX_{gender.upper()}.{ext}"
        if path.is_file():
            return path
    return None


class SmplxBody:
    """SMPL-X posed from a sequence's 165 pose values a frame; joints returned in SMPL's
    24 (SMPL_JOINTS_OF_SMPLX). The hand poses are full rotations (flat_hand_mean)."""

    name = "smplx"

    def __init__(self, smpl_dir: Path | str) -> None:
        self.dir = Path(smpl_dir)
        if not self.dir.is_dir():
            raise FileNotFoundError(f"--smpl-dir {self.dir}: no such folder")
        if not any(find_smplx_file(self.dir, g) for g in ("neutral", "male", "female")):
            raise FileNotFoundError(
                f"--smpl-dir {self.dir}: no SMPL-X model file (SMPLX_NEUTRAL.npz or .pkl, SMPLX_MALE, SMPLX_FEMALE)"
            )
        self._models: dict[str, Any] = {}

    def _model(self, gender: str) -> Any:
        import smplx

        g = _GENDERS.get(str(gender).lower(), "neutral")
        path = find_smplx_file(self.dir, g) or find_smplx_file(self.dir, "neutral")
        if path is None:
            raise FileNotFoundError(f"--smpl-dir {self.dir}: no SMPLX_{g.upper()} nor SMPLX_NEUTRAL model file")
        key = path.name
        if key not in self._models:
            self._models[key] = smplx.SMPLX(
                model_path=str(path),
                gender=g if path.stem.endswith(g.upper()) else "neutral",
                num_betas=10,
                use_pca=False,
                flat_hand_mean=True,
                ext=path.suffix[1:],
            )
        return self._models[key]

    def root_rest(self, betas: np.ndarray, gender: str = "neutral") -> np.ndarray:
        import torch

        out = self._model(gender)(betas=torch.as_tensor(np.asarray(betas, dtype=np.float32)[None, :10]))
        return out.joints[0, 0].detach().numpy().astype(np.float64)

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
        """poses (N, 165); root_world, joints_world and hand are ignored (SMPL-X has its own
        shape, and the sequence's finger poses)."""
        import torch

        m = self._model(gender)
        p = torch.as_tensor(np.asarray(poses, dtype=np.float32).reshape(-1, SMPLX_POSE_SIZE))
        n = p.shape[0]
        out = m(
            betas=torch.as_tensor(np.asarray(betas, dtype=np.float32)[None, :10]).expand(n, -1),
            global_orient=p[:, :3],
            body_pose=p[:, 3:66],
            jaw_pose=p[:, 66:69],
            leye_pose=p[:, 69:72],
            reye_pose=p[:, 72:75],
            left_hand_pose=p[:, 75:120],
            right_hand_pose=p[:, 120:165],
            expression=torch.zeros((n, m.num_expression_coeffs)),
            transl=torch.as_tensor(np.asarray(trans, dtype=np.float32).reshape(-1, 3)),
        )
        faces = np.asarray(m.faces, dtype=np.int32)
        verts = out.vertices.detach().numpy()
        joints = out.joints.detach().numpy().astype(np.float64)[:, list(SMPL_JOINTS_OF_SMPLX)]
        parts = face_parts_from_weights(faces, smpl_part_weights(m.lbs_weights.detach().numpy()))
        face = verts[:, COCO_FACE_VERTICES].astype(np.float64)
        return PosedBodies(verts, faces, joints, None, face, parts)
