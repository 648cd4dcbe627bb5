"""HPE evaluation measures (dissertation 2.5, 6; the 2025 follow-up's 2D measures).

Numpy in, vectorised over frames: joints (N, J, 3) or (N, J, 2) in one unit, results in
that unit; rotations (N, J, 3, 3), results in degrees. Every function returns the mean as
a float, or with ``per_joint=True`` a (J,) array averaged over frames. ``visible`` (N, J),
where a function takes it, selects the joints the mean runs over (say, those under the
blanket); alignments (root, Procrustes) still use every joint.
"""

from __future__ import annotations

import numpy as np

__all__ = ["auc", "mpjae", "mpjpe", "nme", "pa_mpjae", "pa_mpjpe", "pck", "pck_2d", "procrustes_align"]


def _reduce(err: np.ndarray, per_joint: bool):
    return err.mean(axis=0) if per_joint else float(err.mean())


def _check(pred: np.ndarray, gt: np.ndarray, dims: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    pred, gt = np.asarray(pred, dtype=np.float64), np.asarray(gt, dtype=np.float64)
    if pred.shape != gt.shape or pred.ndim != 2 + len(dims) or pred.shape[2:] != dims:
        raise ValueError(f"pred {pred.shape} and gt {gt.shape} must both be (N, J, {', '.join(map(str, dims))})")
    return pred, gt


def joint_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(N, J) Euclidean distances."""
    return np.linalg.norm(np.asarray(pred, float) - np.asarray(gt, float), axis=-1)


def mpjpe(
    pred: np.ndarray,
    gt: np.ndarray,
    per_joint: bool = False,
    root: int | None = None,
    visible: np.ndarray | None = None,
):
    """Mean per-joint position error; ``root`` subtracts that joint from both first."""
    pred, gt = _check(pred, gt, (3,))
    if root is not None:
        pred, gt = pred - pred[:, root : root + 1], gt - gt[:, root : root + 1]
    return _masked_mean(joint_errors(pred, gt), visible, per_joint)


def procrustes_align(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Per frame, the similarity transform (scale, rotation, translation) of pred closest to gt.

    Umeyama's solution with the reflection excluded (det R = +1).
    """
    pred, gt = _check(pred, gt, (3,))
    mp, mg = pred.mean(1, keepdims=True), gt.mean(1, keepdims=True)
    p, g = pred - mp, gt - mg
    cov = np.einsum("nji,njk->nik", g, p)  # (N, 3, 3) sum_j g_j p_j^T
    U, S, Vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones_like(S)
    D[:, -1] = d
    R = U @ (D[:, :, None] * Vt)
    var = (p**2).sum(axis=(1, 2))
    scale = (S * D).sum(1) / np.maximum(var, 1e-18)
    return scale[:, None, None] * np.einsum("nik,njk->nji", R, p) + mg


def pa_mpjpe(pred: np.ndarray, gt: np.ndarray, per_joint: bool = False, visible: np.ndarray | None = None):
    """MPJPE after per-frame similarity Procrustes alignment (over all joints)."""
    return _masked_mean(joint_errors(procrustes_align(pred, gt), gt), visible, per_joint)


def pck(pred: np.ndarray, gt: np.ndarray, threshold: float, per_joint: bool = False, visible: np.ndarray | None = None):
    """Fraction of joints closer than ``threshold`` (same unit as the joints)."""
    pred, gt = _check(pred, gt, (3,))
    return _masked_mean((joint_errors(pred, gt) < threshold).astype(float), visible, per_joint)


def auc(
    pred: np.ndarray, gt: np.ndarray, thresholds: np.ndarray, per_joint: bool = False, visible: np.ndarray | None = None
):
    """Area under the PCK curve over ``thresholds``, normalised to [0, 1] (mean PCK)."""
    pred, gt = _check(pred, gt, (3,))
    err = joint_errors(pred, gt)
    curve = np.stack([(err < t).astype(float) for t in np.asarray(thresholds, float)])  # (T, N, J)
    return _masked_mean(curve.mean(0), visible, per_joint)


def _angles_deg(R: np.ndarray) -> np.ndarray:
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def mpjae(pred_rot: np.ndarray, gt_rot: np.ndarray, per_joint: bool = False):
    """Mean per-joint angle error: the geodesic angle of pred^T gt, degrees."""
    pred, gt = _check(pred_rot, gt_rot, (3, 3))
    return _reduce(_angles_deg(np.swapaxes(pred, -1, -2) @ gt), per_joint)


def pa_mpjae(pred_rot: np.ndarray, gt_rot: np.ndarray, per_joint: bool = False):
    """MPJAE after the one rotation per frame that best aligns all predicted joint rotations
    with the ground truth (orthogonal Procrustes on the stacked matrices)."""
    pred, gt = _check(pred_rot, gt_rot, (3, 3))
    M = np.einsum("njik,njlk->nil", gt, pred)  # sum_j G_j P_j^T
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones((len(M), 3))
    D[:, -1] = d
    R = U @ (D[:, :, None] * Vt)
    aligned = np.einsum("nik,njkl->njil", R, pred)
    return _reduce(_angles_deg(np.swapaxes(aligned, -1, -2) @ gt), per_joint)


def pck_2d(
    pred: np.ndarray,
    gt: np.ndarray,
    threshold: float,
    norm: np.ndarray | None = None,
    visible: np.ndarray | None = None,
    per_joint: bool = False,
    inclusive: bool = False,
):
    """2D PCK: distance below ``threshold`` x ``norm`` (per frame, e.g. bbox size; pixels if None).

    ``visible`` (N, J) selects the labelled joints; the mean is over those. ``inclusive``
    counts a distance equal to the limit as correct (SLP's and MPII's PCKh rule).
    """
    pred, gt = _check(pred, gt, (2,))
    err = joint_errors(pred, gt)
    limit = threshold * (np.ones(len(err)) if norm is None else np.asarray(norm, float))[:, None]
    hit = ((err <= limit) if inclusive else (err < limit)).astype(float)
    return _masked_mean(hit, visible, per_joint)


def nme(pred: np.ndarray, gt: np.ndarray, norm: np.ndarray, visible: np.ndarray | None = None, per_joint: bool = False):
    """Normalised mean error: distance over a per-frame normaliser (N,)."""
    pred, gt = _check(pred, gt, (2,))
    err = joint_errors(pred, gt) / np.asarray(norm, float)[:, None]
    return _masked_mean(err, visible, per_joint)


def _masked_mean(values: np.ndarray, visible: np.ndarray | None, per_joint: bool):
    if visible is None:
        return _reduce(values, per_joint)
    w = np.asarray(visible, float)
    if per_joint:
        return (values * w).sum(0) / np.maximum(w.sum(0), 1e-12)
    return float((values * w).sum() / max(w.sum(), 1e-12))
