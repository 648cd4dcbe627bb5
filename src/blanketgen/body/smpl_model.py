"""SMPL through the `smplx` package, from model files the user supplies (--smpl-dir).

Looks for SMPL_{NEUTRAL,MALE,FEMALE}.pkl (or .npz) in the folder, as smplx does, using the
subject's gender from the sequence file when that file exists and NEUTRAL otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from blanketgen.body.base import PosedBodies, face_parts_from_weights

# SMPL mesh vertices of COCO's face keypoints (nose, left eye, right eye, left ear, right
# ear), as in smplx's vertex_ids['smplh'].
COCO_FACE_VERTICES = (332, 2800, 6260, 583, 4071)

_GENDERS = {"m": "male", "male": "male", "f": "female", "female": "female"}


class SmplBody:
    name = "smpl"

    def __init__(self, smpl_dir: Path | str) -> None:
        self.dir = Path(smpl_dir)
        if not self.dir.is_dir():
            raise FileNotFoundError(f"--smpl-dir {self.dir}: no such folder")
        self._models: dict[str, object] = {}
        self.h36m_regressor = None
        reg = self.dir / "J_regressor_h36m.npy"
        if reg.exists():
            self.h36m_regressor = np.load(reg, allow_pickle=False)
            if self.h36m_regressor.ndim != 2 or self.h36m_regressor.shape[0] != 17:
                raise ValueError(f"{reg}: expected a (17, V) regressor, got shape {self.h36m_regressor.shape}")

    def _model(self, gender: str):
        import smplx

        g = _GENDERS.get(str(gender).lower(), "neutral")
        for ext in ("pkl", "npz"):
            if (self.dir / f"SMPL_{g.upper()}.{ext}").exists():
                break
        else:
            g, ext = "neutral", "pkl" if (self.dir / "SMPL_NEUTRAL.pkl").exists() else "npz"
            if not (self.dir / f"SMPL_NEUTRAL.{ext}").exists():
                raise FileNotFoundError(f"{self.dir}: no SMPL_{_GENDERS.get(str(gender).lower(), 'NEUTRAL').upper()} or SMPL_NEUTRAL model file (.pkl or .npz)")
        key = f"{g}.{ext}"
        if key not in self._models:
            self._models[key] = smplx.SMPL(model_path=str(self.dir), gender=g, ext=ext, num_betas=10)
        return self._models[key]

    def root_rest(self, betas: np.ndarray, gender: str = "neutral") -> np.ndarray:
        import torch

        m = self._model(gender)
        out = m(betas=torch.as_tensor(np.asarray(betas, dtype=np.float32)[None, :10]))
        return out.joints[0, 0].detach().numpy().astype(np.float64)

    def pose(self, poses: np.ndarray, betas: np.ndarray, trans: np.ndarray, gender: str = "neutral",
             root_world: np.ndarray | None = None, joints_world: np.ndarray | None = None) -> PosedBodies:
        import torch

        m = self._model(gender)
        pose_t = torch.as_tensor(np.asarray(poses, dtype=np.float32).reshape(-1, 72))
        n = pose_t.shape[0]
        out = m(
            betas=torch.as_tensor(np.asarray(betas, dtype=np.float32)[None, :10]).expand(n, -1),
            global_orient=pose_t[:, :3], body_pose=pose_t[:, 3:],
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
