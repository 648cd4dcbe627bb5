"""anny fitted to a subject: its phenotypes to the subject's skeleton (and, given SMPL's mesh
of the subject, to that surface), then its rest bones and limb mesh moved onto the subject's
joints (see body.anny_model). Plain numpy and scipy on anny's torch rest model."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from blanketgen.body.retarget import A_SMPL_TO_ANNY, aligned_joints, conformed_heads, segment_offsets

if TYPE_CHECKING:
    from blanketgen.body.anny_model import AnnyBody

log = logging.getLogger(__name__)

# The phenotypes fitted to a subject's skeleton; the others stay at anny's defaults (0.5)
# unless a surface is given (SMPL's mesh of the subject, when SMPL files are): then
# SURFACE_PHENOTYPES are fitted to it, the skeleton's two kept (age is left: it reshapes
# the head and proportions, which the skeleton fixed).
FITTED_PHENOTYPES = ("height", "proportions")
SURFACE_PHENOTYPES = ("gender", "weight", "muscle")


@dataclass(frozen=True)
class AnnyFit:
    """anny fitted to one rest skeleton ((24, 3), SMPL axes, root at the origin)."""

    phenotype: dict[str, float]
    offsets: np.ndarray  # (B, 3, 3) segment offsets C_b
    rest_rotations: np.ndarray  # (B, 3, 3)
    rest_bone_poses: Any  # torch (1, B, 4, 4), heads conformed
    rest_vertices: Any  # torch (1, V, 3), conformed
    residual_m: np.ndarray  # (24,) per joint: anny's fitted skeleton vs the subject's (mean miss removed)
    mesh_shift_m: np.ndarray  # (V,) how far conforming moved each rest vertex (the joints' mean move removed)
    edge_strain: np.ndarray  # (E,) relative change of each mesh edge's length made by conforming


def rest_model(body: AnnyBody, phenotype: dict[str, float]) -> dict[str, Any]:
    """anny's rest model (bone heads and poses, vertices) at ``phenotype``, the others at anny's defaults."""
    torch = body.torch
    kwargs = {k: torch.tensor([v], dtype=torch.float64) for k, v in phenotype.items()}
    coeffs = body.model._get_phenotype_blendshape_coefficients(
        *body.model.get_tensor_inputs(None, kwargs, None, None)[1:]
    )
    return body.model.get_rest_model(coeffs)


def skeleton_misfit(
    body: AnnyBody, rest: dict[str, Any], skeleton: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment offsets, conformed heads, and each SMPL joint's distance (m) between anny's
    skeleton (segments turned onto the subject's, lengths anny's) and the subject's."""
    heads = rest["rest_bone_heads"][0].cpu().numpy()
    C = segment_offsets(body.labels, heads, skeleton)
    moved = conformed_heads(body.labels, body.parents, heads, C, skeleton)
    ours = aligned_joints(body.labels, heads, C) @ A_SMPL_TO_ANNY  # back to SMPL axes
    miss = (ours - ours[0]) - (skeleton - skeleton[0])
    # A miss shared by all joints only shifts the body against its root: not a misfit.
    residual = np.linalg.norm(miss - miss.mean(0), axis=-1)
    return C, moved, residual


def fit_skeleton(body: AnnyBody, skeleton: np.ndarray) -> dict[str, float]:
    """FITTED_PHENOTYPES that bring anny's skeleton closest to ``skeleton`` (root at the origin)."""

    def cost(x: np.ndarray) -> float:
        return float(
            np.sum(
                skeleton_misfit(body, rest_model(body, dict(zip(FITTED_PHENOTYPES, x, strict=True))), skeleton)[2] ** 2
            )
        )

    x0 = np.full(len(FITTED_PHENOTYPES), 0.5)
    best = minimize(cost, x0, method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(x0), options={"maxiter": 50})
    return dict(zip(FITTED_PHENOTYPES, (round(float(v), 3) for v in best.x), strict=True))


def fit_surface(
    body: AnnyBody, phenotype: dict[str, float], skeleton: np.ndarray, surface: np.ndarray
) -> dict[str, float]:
    """SURFACE_PHENOTYPES fitted to the subject's mesh, the skeleton's phenotypes kept:
    the conformed body in the zero pose against ``surface`` (bounded Powell: the nearest-
    vertex cost is piecewise, so finite differences would mislead a gradient method)."""
    tree = cKDTree(surface)

    def cost(x: np.ndarray) -> float:
        shaped = conform(body, {**phenotype, **dict(zip(SURFACE_PHENOTYPES, x, strict=True))}, skeleton)
        return body.surface_chamfer_m(shaped, surface, tree)

    x0 = np.full(len(SURFACE_PHENOTYPES), 0.5)
    before = cost(x0)
    best = minimize(cost, x0, method="Powell", bounds=[(0.0, 1.0)] * len(x0), options={"xtol": 1e-2, "maxfev": 200})
    fitted = {**phenotype, **dict(zip(SURFACE_PHENOTYPES, (round(float(v), 3) for v in best.x), strict=True))}
    log.info(
        "anny's shape fitted to the subject's SMPL mesh: %s; surface distance %.1f mm -> %.1f mm (chamfer, zero pose)",
        {k: fitted[k] for k in SURFACE_PHENOTYPES},
        1000 * before,
        1000 * float(best.fun),
    )
    return fitted


def conform(body: AnnyBody, phenotype: dict[str, float], skeleton: np.ndarray) -> AnnyFit:
    """anny at ``phenotype``, its bones and limb mesh moved onto ``skeleton``'s joints."""
    rest = rest_model(body, phenotype)
    C, moved, residual = skeleton_misfit(body, rest, skeleton)
    heads = rest["rest_bone_heads"][0].cpu().numpy()
    # The mesh moves with its bones (each vertex by its bones' moves, so that posed it lies
    # around them), except the torso's (retarget.TORSO), whose mesh stays.
    move = moved - heads
    move[body.torso_bones] = 0.0
    shift = body.skin_weights @ move  # (V, 3)
    torch = body.torch
    poses = rest["rest_bone_poses"].clone()
    poses[0, :, :3, 3] = torch.from_numpy(moved).to(poses.dtype)
    vertices = rest["rest_vertices"] + torch.from_numpy(shift).to(rest["rest_vertices"].dtype)[None]
    v0 = rest["rest_vertices"][0].cpu().numpy()
    edges = np.concatenate([body.faces[:, [0, 1]], body.faces[:, [1, 2]], body.faces[:, [2, 0]]])
    before = np.linalg.norm(v0[edges[:, 0]] - v0[edges[:, 1]], axis=-1)
    after = np.linalg.norm((v0 + shift)[edges[:, 0]] - (v0 + shift)[edges[:, 1]], axis=-1)
    common = move[body.joint_index].mean(0)  # see skeleton_misfit
    return AnnyFit(
        phenotype,
        C,
        rest["rest_bone_poses"][0, :, :3, :3].cpu().numpy(),
        poses,
        vertices,
        residual,
        np.linalg.norm(shift - common, axis=-1),
        after / np.maximum(before, 1e-9) - 1.0,
    )
