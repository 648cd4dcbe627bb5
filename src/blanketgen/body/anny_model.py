"""The default body: anny (Apache-2.0), driven by SMPL pose parameters through retargeting.

anny builds offline; its first build takes about a minute and caches ~0.8 GB in
ANNY_CACHE_DIR (default ~/.cache/anny). Shape: anny's default phenotype, with its height
phenotype fitted to the subject's skeleton when joint positions are given (pose's
joints_world); SMPL betas do not map onto anny's phenotypes, so body shape is
approximate (pose and joints are not).
"""

from __future__ import annotations

import logging

import numpy as np

from blanketgen.body.base import SMPL_NEUTRAL_J0, PosedBodies, face_parts_from_weights
from blanketgen.body.joints import COCO17
from blanketgen.body.retarget import A_SMPL_TO_ANNY, SMPL_JOINT_BONES, anny_world_orientations, rest_offsets

log = logging.getLogger(__name__)


class AnnyBody:
    name = "anny"

    def __init__(self, batch: int = 32) -> None:
        import torch

        try:  # anny skins with warp, which prints a banner and a CUDA note on stdout by default
            import warp

            warp.config.log_level = warp.LOG_ERROR
        except (ImportError, AttributeError):
            pass
        import anny

        torch.set_num_threads(1)  # measured faster here than the default
        log.info("building the anny body model (first build ~1 min, then cached)")
        self._torch = torch
        self.model = anny.Anny(pose_parameterization="world-orient")
        self.batch = batch
        self.labels = list(self.model.bone_labels)
        self.faces = np.asarray(self.model.get_triangular_faces().cpu().numpy(), dtype=np.int32)
        self._rest_cache: dict[float, tuple] = {}
        self._joint_index = [self.labels.index(b) for b in SMPL_JOINT_BONES]
        self.face_parts = face_parts_from_weights(self.faces, self._smpl_part_weights())
        # anny's own COCO regressor, for the face landmarks the SMPL skeleton does not have.
        self._face = anny.KeypointsRegressor.coco(self.model, labels=list(COCO17[:5]))

    def _smpl_part_weights(self) -> np.ndarray:
        """(V, 24) anny's skinning weights summed into SMPL's parts: each bone counts for
        the nearest SMPL joint bone at or above it (fingers for the hand, toes for the foot)."""
        parents = list(self.model.bone_parents)
        smpl_of = {b: k for k, b in enumerate(SMPL_JOINT_BONES)}
        part = np.zeros(len(self.labels), dtype=int)
        for i in range(len(self.labels)):
            j = i
            while j >= 0 and self.labels[j] not in smpl_of:
                j = parents[j]
            part[i] = smpl_of[self.labels[j]] if j >= 0 else 0
        idx = self.model.vertex_bone_indices.cpu().numpy()
        w = self.model.vertex_bone_weights.cpu().numpy()
        out = np.zeros((idx.shape[0], 24))
        np.add.at(out, (np.repeat(np.arange(idx.shape[0]), idx.shape[1]), part[idx].reshape(-1)), w.reshape(-1))
        return out

    def _rest(self, height: float):
        if height not in self._rest_cache:
            torch = self._torch
            coeffs = self.model._get_phenotype_blendshape_coefficients(
                *self.model.get_tensor_inputs(None, {"height": torch.tensor([height], dtype=torch.float64)}, None, None)[1:]
            )
            rest = self.model.get_rest_model(coeffs)
            R = rest["rest_bone_poses"][0, :, :3, :3].cpu().numpy()
            heads = rest["rest_bone_heads"][0].cpu().numpy()
            C = rest_offsets(self.labels, list(self.model.bone_parents), heads)
            self._rest_cache[height] = (R, heads, C)
        return self._rest_cache[height]

    def root_rest(self, betas: np.ndarray, gender: str = "neutral") -> np.ndarray:
        return SMPL_NEUTRAL_J0.copy()

    def fit_height(self, joints_world: np.ndarray) -> float:
        """The height phenotype (0..1, steps of 0.1) whose skeleton length best matches the
        subject's, so the mesh fills the subject's joints.

        Skeleton length = legs (hip-knee-ankle, mean of both sides) plus spine (pelvis to
        head through SMPL's spine joints): bone lengths, so any pose gives the same value
        (an ankle-to-head distance would shrink whenever a knee bends).
        """
        target = float(np.median(_skeleton_length(np.asarray(joints_world).reshape(-1, 24, 3))))
        best, best_err = 0.5, np.inf
        for h in np.linspace(0.0, 1.0, 11):
            _, heads, _ = self._rest(float(h))
            length = float(_skeleton_length(heads[self._joint_index][None])[0])
            if abs(length - target) < best_err:
                best, best_err = float(h), abs(length - target)
        return best

    def pose(self, poses: np.ndarray, betas: np.ndarray, trans: np.ndarray, gender: str = "neutral",
             root_world: np.ndarray | None = None, joints_world: np.ndarray | None = None) -> PosedBodies:
        torch = self._torch
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 72)
        n = poses.shape[0]
        height = 0.5 if joints_world is None else self.fit_height(np.asarray(joints_world).reshape(-1, 24, 3))
        if root_world is None and joints_world is not None:
            root_world = np.asarray(joints_world).reshape(-1, 24, 3)[:, 0]
        if root_world is None:
            root_world = np.asarray(trans, dtype=np.float64) + SMPL_NEUTRAL_J0
        R, _heads, C = self._rest(height)
        D = anny_world_orientations(poses, self.labels, R, C)
        A = A_SMPL_TO_ANNY
        verts, joints, face = [], [], []
        for s in range(0, n, self.batch):
            e = min(n, s + self.batch)
            H = np.tile(np.eye(4), (e - s, len(self.labels), 1, 1))
            H[:, :, :3, :3] = D[s:e]
            H[:, 0, :3, 3] = np.asarray(root_world[s:e]) @ A.T
            out = self.model(pose_parameters=torch.from_numpy(H), phenotype_kwargs={"height": torch.tensor([height], dtype=torch.float64)})
            v = out["vertices"].detach().cpu().numpy() @ A  # back to the dataset's axes
            j = out["bone_poses"][:, self._joint_index, :3, 3].detach().cpu().numpy() @ A
            verts.append(v.astype(np.float32))
            joints.append(j)
            face.append(self._face(out).detach().cpu().numpy() @ A)
        return PosedBodies(np.concatenate(verts), self.faces, np.concatenate(joints), face=np.concatenate(face),
                           face_parts=self.face_parts)


_LEGS = ((1, 4), (4, 7), (2, 5), (5, 8))
_SPINE = ((0, 3), (3, 6), (6, 9), (9, 12), (12, 15))


def _skeleton_length(j: np.ndarray) -> np.ndarray:
    """(N, 24, 3) SMPL-order joints -> (N,) mean leg length plus spine length."""
    bone = lambda a, b: np.linalg.norm(j[:, a] - j[:, b], axis=-1)
    return 0.5 * sum(bone(a, b) for a, b in _LEGS) + sum(bone(a, b) for a, b in _SPINE)
