import numpy as np
import pytest

from blanketgen.body.retarget import smpl_world_rotations


def _joints(body, pose):
    return body.pose(pose[None], np.zeros(10), np.zeros((1, 3)), root_world=np.zeros((1, 3))).joints[0]


def test_anny_zero_smpl_pose_is_a_t_pose(anny_body):
    j = _joints(anny_body, np.zeros(72))
    arm = j[20] - j[16]  # left wrist - left shoulder
    assert arm[0] > 0.4 and abs(arm[1]) < 0.03 and abs(arm[2]) < 0.05  # horizontal, to the body's left (+X)
    assert j[15][1] - j[0][1] > 0.45  # head above the pelvis (Y up)
    assert j[7][1] < j[4][1] < j[1][1]  # ankle below knee below hip


def test_anny_knee_flexion_moves_the_ankle_backwards(anny_body):
    pose = np.zeros(72)
    pose[4 * 3] = np.pi / 2  # left knee, positive about X, as in SMPL
    j0, j1 = _joints(anny_body, np.zeros(72)), _joints(anny_body, pose)
    shin = j1[7] - j1[4]
    assert shin[2] < -0.3 and abs(shin[1]) < 0.08  # horizontal, behind (-Z)
    assert np.allclose(j1[8], j0[8], atol=1e-6)  # the other leg stays


def test_anny_global_orientation_lies_the_body_on_its_back(anny_body):
    pose = np.zeros(72)
    pose[0] = -np.pi / 2
    out = anny_body.pose(pose[None], np.zeros(10), np.zeros((1, 3)), root_world=np.array([[0.0, 1.0, 0.0]]))
    j = out.joints[0]
    assert np.allclose(j[0], [0, 1, 0], atol=1e-6)  # pelvis exactly where asked
    assert j[15][2] < -0.45 and abs(j[15][1] - 1.0) < 0.1  # head along -Z, same height
    nose_side = out.vertices[0][:, 1].max() - 1.0
    assert nose_side > 0.08  # the front (face, toes) points up


def test_smpl_path_through_smplx_with_a_generated_model(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import TPOSE, write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    body = SmplBody(tmp_path / "smpl")
    rng = np.random.default_rng(0)
    poses = rng.normal(0, 0.3, (3, 72))
    trans = rng.normal(0, 0.5, (3, 3))
    out = body.pose(poses, np.zeros(10), trans, "m")  # no male file: falls back to neutral
    assert out.vertices.shape == (3, 6890, 3) and out.joints.shape == (3, 24, 3)
    # Joints follow SMPL's kinematics: pelvis = J0 + trans; child = parent + G_parent (rest offset).
    G = smpl_world_rotations(poses)
    assert np.allclose(out.joints[:, 0], TPOSE[0] + trans, atol=1e-5)
    expect_knee = out.joints[:, 1] + np.einsum("nij,j->ni", G[:, 1], TPOSE[4] - TPOSE[1])
    assert np.allclose(out.joints[:, 4], expect_knee, atol=1e-5)
    assert np.allclose(body.root_rest(np.zeros(10)), TPOSE[0], atol=1e-6)


def test_anny_height_is_fitted_to_the_subjects_skeleton(anny_body):
    pose = np.zeros((1, 72))
    tall = anny_body.pose(pose, np.zeros(10), np.zeros((1, 3)), root_world=np.zeros((1, 3)))
    assert anny_body.fit_height(tall.joints) == 0.5  # the default phenotype's own skeleton
    bent = np.zeros((1, 72))
    bent[0, 4 * 3] = bent[0, 5 * 3] = 1.5  # knees bent: the same body, whatever the pose
    assert anny_body.fit_height(anny_body.pose(bent, np.zeros(10), np.zeros((1, 3)), root_world=np.zeros((1, 3))).joints) == 0.5
    small = tall.joints * 0.9  # a subject 10 % shorter
    fitted = anny_body.pose(pose, np.zeros(10), None, joints_world=small)
    assert anny_body.fit_height(small) < 0.5
    length = lambda j: np.linalg.norm(j[0, 15] - 0.5 * (j[0, 7] + j[0, 8]))
    assert abs(length(fitted.joints) - length(small)) < abs(length(tall.joints) - length(small))
    assert np.allclose(fitted.joints[0, 0], small[0, 0])  # pelvis placed at the subject's


def test_smpl_path_uses_a_user_h36m_regressor(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    reg = np.zeros((17, 6890))
    reg[np.arange(17), 6 * np.arange(17)] = 1.0  # joint k = first vertex of octahedron k
    np.save(tmp_path / "smpl" / "J_regressor_h36m.npy", reg)
    out = SmplBody(tmp_path / "smpl").pose(np.zeros((2, 72)), np.zeros(10), np.zeros((2, 3)))
    assert out.h36m.shape == (2, 17, 3)
    assert np.allclose(out.h36m[:, 3], out.vertices[:, 18])
    np.save(tmp_path / "smpl" / "J_regressor_h36m.npy", np.zeros((24, 6890)))
    with pytest.raises(ValueError, match=r"\(17, V\) regressor"):
        SmplBody(tmp_path / "smpl")


def test_smpl_path_names_the_missing_folder(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    with pytest.raises(FileNotFoundError, match="no such folder"):
        SmplBody(tmp_path / "missing")
