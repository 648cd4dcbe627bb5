import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from blanketgen import metrics as M


@pytest.fixture
def joints():
    return np.random.default_rng(0).normal(size=(5, 14, 3))


def test_similar_copy_has_zero_pa_mpjpe_but_positive_mpjpe(joints):
    R = Rotation.from_euler("xyz", [30, -20, 50], degrees=True).as_matrix()
    moved = 1.7 * joints @ R.T + [0.3, -1.0, 2.0]
    assert M.pa_mpjpe(moved, joints) < 1e-9
    assert M.mpjpe(moved, joints) > 0.5


def test_reflection_is_not_allowed_in_procrustes(joints):
    mirrored = joints * [-1, 1, 1]
    assert M.pa_mpjpe(mirrored, joints) > 0.1


def test_mpjpe_by_hand():
    gt = np.zeros((2, 2, 3))
    pred = np.array([[[3, 4, 0], [0, 0, 1]], [[0, 0, 0], [0, 2, 0]]], float)
    assert M.mpjpe(pred, gt) == pytest.approx((5 + 1 + 0 + 2) / 4)
    assert np.allclose(M.mpjpe(pred, gt, per_joint=True), [2.5, 1.5])
    assert M.mpjpe(pred, gt, root=0) == pytest.approx((0 + np.sqrt(9 + 16 + 1) + 0 + 2) / 4)


def test_pck_and_auc_on_constructed_errors():
    gt = np.zeros((1, 4, 3))
    pred = np.zeros((1, 4, 3))
    pred[0, :, 0] = [10, 40, 80, 200]  # errors in mm
    assert M.pck(pred, gt, 50) == 0.5
    assert np.allclose(M.pck(pred, gt, 100, per_joint=True), [1, 1, 1, 0])
    # thresholds 0..150 step 50: PCK = 0, .5, .75, .75 -> mean 0.5
    assert M.auc(pred, gt, np.array([0, 50, 100, 150])) == pytest.approx(0.5)


def test_mpjae_and_pa_mpjae():
    rng = np.random.default_rng(1)
    gt = Rotation.from_rotvec(rng.normal(size=(6, 3))).as_matrix().reshape(2, 3, 3, 3)
    err = Rotation.from_rotvec([0, 0, np.deg2rad(10)]).as_matrix()
    pred = gt @ err
    assert M.mpjae(pred, gt) == pytest.approx(10.0)
    glob = Rotation.from_euler("y", 40, degrees=True).as_matrix()
    turned = np.einsum("ik,njkl->njil", glob, gt)
    assert M.mpjae(turned, gt) > 10
    assert M.pa_mpjae(turned, gt) < 1e-6


def test_2d_measures():
    gt = np.zeros((2, 3, 2))
    pred = np.zeros((2, 3, 2))
    pred[:, :, 0] = [[1, 5, 20], [2, 2, 2]]
    assert M.pck_2d(pred, gt, 0.1, norm=np.array([100.0, 10.0])) == pytest.approx((2 + 0) / 6)
    assert M.nme(pred, gt, norm=np.array([10.0, 10.0])) == pytest.approx((0.1 + 0.5 + 2 + 0.6) / 6)
    vis = np.array([[1, 1, 0], [0, 0, 0]])
    assert M.pck_2d(pred, gt, 10, visible=vis) == 1.0


def test_shape_mismatch_is_explained():
    with pytest.raises(ValueError, match=r"\(N, J, 3\)"):
        M.mpjpe(np.zeros((2, 3, 3)), np.zeros((2, 4, 3)))
