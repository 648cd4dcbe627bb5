"""The default body: anny (Apache-2.0), driven by SMPL pose parameters through retargeting
and fitted to the subject's own SMPL skeleton.

anny builds offline; its first build takes about a minute and caches ~0.8 GB in
ANNY_CACHE_DIR (default ~/.cache/anny).

Fit, per subject (body.anny_fit): the rest skeleton is read back from the sequence's poses and joints
(body.skeleton.rest_skeleton; SMPL's neutral one when there are no joints). anny's
phenotypes (height, proportions) are fitted so that its own skeleton, each segment turned
onto the subject's, lies as close as it can to the subject's joints; the residual is then
closed by moving anny's rest bones onto the subject's joints, and its limb and head mesh
with them (each vertex by its skinning weights' blend of its bones' moves; the torso's mesh
stays, see retarget.TORSO). Posed, the limbs pivot where the data's joints are, so the
blanket drapes over the body the labels describe. The AnnyFit that ``fit(...)`` returns
holds both figures: how far anny's fitted skeleton was from the subject's (the residual)
and how far, and with how much stretch, the mesh had to move.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from blanketgen.body.anny_fit import AnnyFit, conform, fit_skeleton, fit_surface, rest_model, skeleton_misfit
from blanketgen.body.base import PosedBodies, face_parts_from_weights
from blanketgen.body.hands import apply_hand, check_hand, finger_rotations
from blanketgen.body.joints import COCO17
from blanketgen.body.retarget import (
    A_SMPL_TO_ANNY,
    SMPL_JOINT_BONES,
    TORSO,
    anny_world_orientations,
    driver_joint,
)
from blanketgen.body.skeleton import SMPL_NEUTRAL_J0, SMPL_NEUTRAL_REST, rest_skeleton
from blanketgen.mesh.surface import chamfer_m
from blanketgen.silence import fd_silenced

log = logging.getLogger(__name__)

# SMPL's mesh is only the subject's when its betas give the subject's skeleton: when SMPL's
# joints for them lie further than this (mean) from the sequence's, the shape is not fitted
# to it (a fit would push the height and limb mismatch into gender, weight and muscle).
SURFACE_MAX_SKELETON_GAP_M = 0.02


class AnnyBody:
    name = "anny"

    def __init__(self, batch: int = 32, smpl_dir: Path | str | None = None) -> None:
        """``smpl_dir``: the user's SMPL files; each subject's anny is then also shaped like
        SMPL's mesh of them (``fit``'s surface)."""
        import torch

        try:  # anny skins with warp, which prints a banner (stdout) and, without a GPU, a CUDA note (stderr)
            import warp

            warp.config.log_level = warp.LOG_ERROR
            with fd_silenced(1), fd_silenced(2):
                warp.init()
        except (ImportError, AttributeError):
            pass
        import anny

        log.info("building the anny body model (first build ~1 min, then cached)")
        self.torch = torch
        self.model = anny.Anny(pose_parameterization="world-orient")
        self.batch = batch
        self.labels = list(self.model.bone_labels)
        self.faces = np.asarray(self.model.get_triangular_faces().cpu().numpy(), dtype=np.int32)
        self.parents = list(self.model.bone_parents)
        self._fits: dict[bytes, AnnyFit] = {}
        self._smpl: Any = None
        if smpl_dir is not None:
            from blanketgen.body.smpl_model import SmplBody

            self._smpl = SmplBody(smpl_dir)
        self.joint_index = [self.labels.index(b) for b in SMPL_JOINT_BONES]
        self.torso_bones = [i for i, b in enumerate(self.labels) if driver_joint(b) in TORSO]
        self.face_parts = face_parts_from_weights(self.faces, self._smpl_part_weights())
        idx = self.model.vertex_bone_indices.cpu().numpy()
        self.skin_weights = np.zeros((idx.shape[0], len(self.labels)))  # (V, B) skinning weights
        np.add.at(
            self.skin_weights,
            (np.repeat(np.arange(idx.shape[0]), idx.shape[1]), idx.reshape(-1)),
            self.model.vertex_bone_weights.cpu().numpy().reshape(-1),
        )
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

    def fit(self, skeleton: np.ndarray, surface: np.ndarray | None = None) -> AnnyFit:
        """anny fitted to ``skeleton`` (see the module docstring), and its shape beyond the
        skeleton to ``surface`` when given ((V, 3) the subject's mesh in SMPL's zero pose,
        its root joint at the origin, SMPL axes); cached per skeleton and surface."""
        skeleton = np.asarray(skeleton, dtype=np.float64) - np.asarray(skeleton)[0]
        key = np.round(skeleton, 4).tobytes() + (b"" if surface is None else np.round(np.asarray(surface), 4).tobytes())
        if key in self._fits:
            return self._fits[key]
        phenotype = fit_skeleton(self, skeleton)
        if surface is not None:
            phenotype = fit_surface(self, phenotype, skeleton, np.asarray(surface, dtype=np.float64))
        fit = conform(self, phenotype, skeleton)
        log.info(
            "anny fitted to the subject's skeleton: %s; its own joints were %.1f mm off on average (at most %.1f mm) "
            "before its bones and mesh were moved onto them",
            phenotype,
            1000 * fit.residual_m.mean(),
            1000 * fit.residual_m.max(),
        )
        self._fits[key] = fit
        return fit

    def zero_pose_vertices(self, fit: AnnyFit) -> np.ndarray:
        """(V, 3) anny as ``fit`` shaped it in SMPL's zero pose, root bone at the origin, SMPL
        axes: the frame in which its shape is compared with SMPL's mesh (``fit``'s surface)."""
        return self.pose_fitted(fit, np.zeros((1, 72)), np.zeros((1, 3))).vertices[0].astype(np.float64)

    def surface_chamfer_m(self, fit: AnnyFit, surface: np.ndarray, tree: cKDTree | None = None) -> float:
        """How far anny as ``fit`` shaped it lies from ``surface`` in the zero pose
        (mesh.surface.chamfer_m; ``tree``: a prebuilt tree of ``surface``)."""
        return chamfer_m(self.zero_pose_vertices(fit), surface, tree)

    def skeleton_residual(self, phenotype: dict[str, float], skeleton: np.ndarray) -> np.ndarray:
        """(24,) metres: anny's skeleton at ``phenotype`` against ``skeleton`` (as AnnyFit.residual_m)."""
        skeleton = np.asarray(skeleton, dtype=np.float64) - np.asarray(skeleton)[0]
        return skeleton_misfit(self, rest_model(self, phenotype), skeleton)[2]

    def unfitted(self, fit: AnnyFit) -> AnnyFit:
        """``fit`` without the last step: anny's own bones and mesh at the fitted phenotype,
        its segments turned onto the subject's. What the benchmark compares against."""
        rest = rest_model(self, fit.phenotype)
        return replace(fit, rest_bone_poses=rest["rest_bone_poses"], rest_vertices=rest["rest_vertices"])

    def root_rest(self, betas: np.ndarray, gender: str = "neutral") -> np.ndarray:
        return SMPL_NEUTRAL_J0.copy() if self._smpl is None else self._smpl.root_rest(betas, gender)

    def _smpl_surface(
        self, skeleton: np.ndarray | None, betas: np.ndarray, gender: str
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(the skeleton to fit: SMPL's for ``betas`` when the sequence gives none, and SMPL's
        mesh of the subject to fit the shape to, or None when it is not the subject's)."""
        surface, joints = self._smpl.zero_pose(betas, gender)
        if skeleton is None:
            return joints, surface
        gap = float(np.linalg.norm((skeleton - skeleton[0]) - joints, axis=-1).mean())
        if gap > SURFACE_MAX_SKELETON_GAP_M:
            log.warning(
                "SMPL's joints for the subject's betas lie %.0f mm (mean) from the sequence's skeleton: anny's "
                "shape is fitted to the skeleton only, not to SMPL's mesh",
                1000 * gap,
            )
            return skeleton, None
        return skeleton, surface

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
        check_hand(hand)
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 72)
        skeleton = None
        if joints_world is not None:
            joints_world = np.asarray(joints_world, dtype=np.float64).reshape(-1, 24, 3)
            skeleton = rest_skeleton(poses, joints_world)
            if root_world is None:
                root_world = joints_world[:, 0]
        surface = None
        if self._smpl is not None:
            skeleton, surface = self._smpl_surface(skeleton, betas, gender)
        if root_world is None:
            root_world = np.asarray(trans, dtype=np.float64) + self.root_rest(betas, gender)
        return self.pose_fitted(
            self.fit(SMPL_NEUTRAL_REST if skeleton is None else skeleton, surface), poses, root_world, hand
        )

    def pose_fitted(
        self, fit: AnnyFit, poses: np.ndarray, root_world: np.ndarray, hand: str | None = None
    ) -> PosedBodies:
        """``poses`` on anny as ``fit`` shaped it, the root bone at ``root_world`` (N, 3), the
        fingers in ``hand`` position (body.hands; None: anny's rest hand, fingers straight)."""
        torch = self.torch
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 72)
        n = poses.shape[0]
        D = anny_world_orientations(poses, self.labels, fit.rest_rotations, fit.offsets)
        if hand is not None:
            D = apply_hand(D, fit.rest_rotations, self.parents, finger_rotations(hand, self.labels))
        A = A_SMPL_TO_ANNY
        verts, joints, face = [], [], []
        for s in range(0, n, self.batch):
            e = min(n, s + self.batch)
            H = np.tile(np.eye(4), (e - s, len(self.labels), 1, 1))
            H[:, :, :3, :3] = D[s:e]
            H[:, 0, :3, 3] = np.asarray(root_world[s:e]) @ A.T
            transforms, bone_poses = self.model.get_bone_transforms(torch.from_numpy(H), fit.rest_bone_poses)
            v = self.model.get_skinned_vertices(
                bone_transforms=transforms, rest_vertices=fit.rest_vertices.expand(e - s, -1, -1)
            )
            face.append(self._face({"vertices": v}).detach().cpu().numpy() @ A)
            verts.append((v.detach().cpu().numpy() @ A).astype(np.float32))  # back to the dataset's axes
            joints.append(bone_poses[:, self.joint_index, :3, 3].detach().cpu().numpy() @ A)
        return PosedBodies(
            np.concatenate(verts),
            self.faces,
            np.concatenate(joints),
            face=np.concatenate(face),
            face_parts=self.face_parts,
        )
