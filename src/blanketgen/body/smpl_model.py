"""SMPL through the `smplx` package, from model files the user supplies (--smpl-dir).

Reads the official files (``basicmodel_*_lbs_10_207_0_v*.pkl``) or smplx's names
(``SMPL_{NEUTRAL,MALE,FEMALE}.pkl`` / ``.npz``) without chumpy (body.smpl_file), using the
subject's gender from the sequence file when that file exists and neutral otherwise.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from blanketgen.body.base import PosedBodies, face_parts_from_weights
from blanketgen.body.smpl_file import GENDERS, SmplFileError, find_smpl_file, load_smpl_file

# SMPL mesh vertices of COCO's face keypoints (nose, left eye, right eye, left ear, right
# ear), as in smplx's vertex_ids['smplh'].
COCO_FACE_VERTICES = (332, 2800, 6260, 583, 4071)

_GENDERS = {"m": "male", "male": "male", "f": "female", "female": "female"}


def _has_file(folder: Path, gender: str) -> bool:
    try:
        find_smpl_file(folder, gender)
    except SmplFileError:
        return False
    return True


class SmplBody:
    name = "smpl"

    def __init__(self, smpl_dir: Path | str) -> None:
        self.dir = Path(smpl_dir)
        if not self.dir.is_dir():
            raise FileNotFoundError(f"--smpl-dir {self.dir}: no such folder")
        if not any(_has_file(self.dir, g) for g in GENDERS):
            find_smpl_file(self.dir, "neutral")  # raises, naming the folder and the file names looked for
        self._models: dict[str, Any] = {}
        self.h36m_regressor = None
        reg = self.dir / "J_regressor_h36m.npy"
        if reg.exists():
            self.h36m_regressor = np.load(reg, allow_pickle=False)
            if self.h36m_regressor.ndim != 2 or self.h36m_regressor.shape[0] != 17:
                raise ValueError(f"{reg}: expected a (17, V) regressor, got shape {self.h36m_regressor.shape}")

    def _model(self, gender: str) -> Any:
        """smplx's SMPL for the subject's gender (neutral when that file is absent), built
        from our own reading of the file (body.smpl_file: no chumpy needed)."""
        import smplx
        from smplx.utils import Struct

        g = _GENDERS.get(str(gender).lower(), "neutral")
        try:
            path = find_smpl_file(self.dir, g)
        except SmplFileError:
            if g == "neutral":
                raise
            path = find_smpl_file(self.dir, "neutral")  # names both files in its error
            g = "neutral"
        if g not in self._models:
            data = load_smpl_file(path)
            self._models[g] = smplx.SMPL(model_path=str(self.dir), data_struct=Struct(**data), gender=g, num_betas=10)
        return self._models[g]

    def root_rest(self, betas: np.ndarray, gender: str = "neutral") -> np.ndarray:
        import torch

        m = self._model(gender)
        out = m(betas=torch.as_tensor(np.asarray(betas, dtype=np.float32)[None, :10]))
        return out.joints[0, 0].detach().numpy().astype(np.float64)

    def zero_pose(self, betas: np.ndarray, gender: str = "neutral") -> tuple[np.ndarray, np.ndarray]:
        """((6890, 3) mesh, (24, 3) joints) of the subject in the zero pose, root joint at the
        origin: the surface and skeleton anny's shape is fitted to when SMPL files are given
        (AnnyBody's ``smpl_dir``)."""
        body = self.pose(np.zeros((1, 72)), betas, np.zeros((1, 3)), gender)
        root = body.joints[0, 0]
        return (body.vertices[0] - root).astype(np.float64), (body.joints[0] - root).astype(np.float64)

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
        import torch

        m = self._model(gender)
        pose_t = torch.as_tensor(np.asarray(poses, dtype=np.float32).reshape(-1, 72))
        n = pose_t.shape[0]
        out = m(
            betas=torch.as_tensor(np.asarray(betas, dtype=np.float32)[None, :10]).expand(n, -1),
            global_orient=pose_t[:, :3],
            body_pose=pose_t[:, 3:],
            transl=torch.as_tensor(np.asarray(trans, dtype=np.float32).reshape(-1, 3)),
        )
        faces = np.asarray(m.faces, dtype=np.int32)
        verts = out.vertices.detach().numpy()
        h36m = None
        if self.h36m_regressor is not None:  # HybrIK's J_regressor_h36m.npy, (17, 6890)
            h36m = np.einsum("jv,nvc->njc", self.h36m_regressor, verts.astype(np.float64))
        face = verts[:, COCO_FACE_VERTICES].astype(np.float64)
        parts = face_parts_from_weights(faces, m.lbs_weights.detach().numpy())
        return PosedBodies(verts, faces, out.joints[:, :24].detach().numpy().astype(np.float64), h36m, face, parts)
