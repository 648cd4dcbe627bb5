import numpy as np
import pytest

from blanketgen.body.skeleton import world_rotations as smpl_world_rotations
from blanketgen.study.movements import sampled_poses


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


@pytest.mark.parametrize("scale", [1.0, 0.88])
def test_anny_joints_follow_smpl_kinematics_of_the_subjects_skeleton(anny_body, scale):
    """The data's joints are SMPL's kinematics on the subject's skeleton (made here by the
    tests' own forward kinematics); anny, posed by the same poses and fitted to those
    joints, must put its joints there: limbs, spine and head to the millimetre, the hand
    and toe points (anny's own, see retarget.EXTREMITIES) within a few centimetres."""
    from blanketgen.body.skeleton import SMPL_NEUTRAL_REST

    from conftest import smpl_fk

    rest = SMPL_NEUTRAL_REST * scale
    poses = sampled_poses(30)
    trans = np.random.default_rng(1).normal(0, 1.0, (30, 3))
    joints = smpl_fk(poses, trans, rest)
    out = anny_body.pose(poses, np.zeros(10), trans, joints_world=joints)
    err = np.linalg.norm(out.joints - joints, axis=-1)
    pivots = [j for j in range(24) if j not in (10, 11, 22, 23)]
    assert err[:, pivots].max() < 1e-3
    assert err.max() < 0.05
    assert err.mean() <= 0.015 and np.percentile(err, 95) <= 0.040  # the body-fit gate


def test_anny_limb_mesh_lies_along_the_subjects_bones(anny_body):
    """The mesh, not only the joints: in a bent pose each limb part's vertices sit around
    the segment between its two joints (a mesh pivoting about anny's own hip or shoulder
    would leave them centimetres off it)."""
    from blanketgen.body.skeleton import SMPL_NEUTRAL_REST

    from conftest import smpl_fk

    pose = np.zeros((1, 24, 3))
    pose[0, 1, 0], pose[0, 4, 0] = -1.4, 1.6  # left hip and knee flexed
    pose[0, 16, 2], pose[0, 18, 1] = -0.9, -1.3  # left arm down, elbow bent
    pose = pose.reshape(1, 72)
    joints = smpl_fk(pose, np.zeros((1, 3)), SMPL_NEUTRAL_REST * 0.95)
    out = anny_body.pose(pose, np.zeros(10), np.zeros((1, 3)), joints_world=joints)
    # part, its bone, the median distance of its vertices from the bone's line, where along it they centre
    limbs = (
        (1, (1, 4), 0.09, 0.42),
        (4, (4, 7), 0.06, 0.42),
        (16, (16, 18), 0.05, 0.30),
        (18, (18, 20), 0.035, 0.42),
        (20, (20, 22), 0.05, None),
    )
    for part, (a, b), radius, centre in limbs:
        tri = out.faces[out.face_parts == part]
        v = out.vertices[0][np.unique(tri)].astype(np.float64)
        seg = joints[0, b] - joints[0, a]
        t = (v - joints[0, a]) @ seg / (seg @ seg)
        off = np.linalg.norm(v - joints[0, a] - t[:, None] * seg, axis=-1)
        # Around the bone: the upper arm and forearm 4.3 and 2.6 cm (a limb's radius), the hand
        # 4.0 cm, measured; 6.3, 5.4 and 7.7 cm when the arm's mesh did not move with its bones.
        assert np.median(off) < radius, (part, np.median(off))
        # Centred on the bone: anny's unmoved mesh has its thigh, shin and upper arm toward
        # its own hip and shoulder (upper arm median 0.19 measured); the fitted upper arm's is
        # 0.36, its deltoid's bulk past the shoulder joint (from 11 % before it to 94 % along).
        if centre is not None:
            assert centre < np.median(t) < 0.62, (part, np.median(t))


def test_anny_phenotype_follows_the_subjects_size(anny_body):
    from blanketgen.body.skeleton import SMPL_NEUTRAL_REST

    full, small = anny_body.fit(SMPL_NEUTRAL_REST), anny_body.fit(SMPL_NEUTRAL_REST * 0.88)
    assert small.phenotype["height"] < full.phenotype["height"]
    anny_body._fits.clear()  # fit afresh: the same skeleton elsewhere is the same subject
    assert anny_body.fit(SMPL_NEUTRAL_REST + 1.0).phenotype == full.phenotype
    assert small.mesh_shift_m.max() < 0.10  # the residual is closed by moving the mesh a few centimetres


def test_the_rest_skeleton_is_read_back_from_poses_and_joints():
    from blanketgen.body.skeleton import SMPL_NEUTRAL_REST, forward_kinematics, rest_skeleton

    from conftest import smpl_fk

    rest = SMPL_NEUTRAL_REST * 1.07
    poses = sampled_poses(12, seed=3)
    trans = np.random.default_rng(4).normal(0, 1.0, (12, 3))
    joints = smpl_fk(poses, trans, rest)
    assert np.allclose(rest_skeleton(poses, joints), rest - rest[0], atol=1e-9)
    assert np.allclose(forward_kinematics(poses, trans, rest), joints, atol=1e-9)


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


def test_anny_shows_the_protocol_s_hand_positions_on_its_fingers_and_keeps_the_24_joints(anny_body):
    from blanketgen.body.hands import HAND_POSITIONS
    from blanketgen.synth.recordings import HANDS

    assert set(HANDS) == set(HAND_POSITIONS)  # every position a plan can name has a pose
    zero = np.zeros((1, 72))
    rest = anny_body.pose(zero, np.zeros(10), np.zeros((1, 3)))
    posed = {h: anny_body.pose(zero, np.zeros(10), np.zeros((1, 3)), hand=h) for h in HAND_POSITIONS}
    w = anny_body.model.vertex_bone_weights.cpu().numpy()
    idx = anny_body.model.vertex_bone_indices.cpu().numpy()

    def tips(finger: int, side: str = "L") -> np.ndarray:
        """Vertices skinned mostly to the finger's last segment."""
        b = anny_body.labels.index(f"finger{finger}-3.{side}")
        return ((idx == b) * w).sum(1) > 0.8

    def reach(p, finger: int, side: str = "L", joint: int = 20) -> float:  # tip distance from the wrist joint
        return float(np.linalg.norm(p.vertices[0][tips(finger, side)] - p.joints[0, joint], axis=1).mean())

    def gap(p, a: int, b: int, side: str) -> float:  # between two finger tips
        return float(np.linalg.norm(p.vertices[0][tips(a, side)].mean(0) - p.vertices[0][tips(b, side)].mean(0)))

    for h, p in posed.items():
        assert np.allclose(p.joints, rest.joints, atol=1e-9), h  # the ground truth does not move
    for side, joint in (("L", 20), ("R", 21)):
        straight = reach(rest, 3, side, joint)
        assert reach(posed["closed fist"], 3, side, joint) < 0.8 * straight, side  # curled toward the wrist
        assert 0.8 * straight < reach(posed["relaxed"], 3, side, joint) < 0.99 * straight, side  # a little curled
        # Fanned out on both hands (the spread's sign is mirrored on the right), closed when touching.
        assert gap(posed["fingers spread"], 2, 5, side) > 1.3 * gap(rest, 2, 5, side), side
        assert gap(posed["fingers stretched touching"], 2, 5, side) < gap(rest, 2, 5, side), side
    assert np.abs(posed["fingers spread"].vertices[0] - rest.vertices[0]).max() > 0.01  # it is the mesh that moves
    with pytest.raises(ValueError, match="hand position 'wave'"):
        anny_body.pose(zero, np.zeros(10), np.zeros((1, 3)), hand="wave")


def test_anny_s_shape_is_fitted_to_a_subject_s_surface_and_recovers_a_known_one(anny_body):
    """The surface of an anny of a known build (every other vertex: not the vertex set the
    fit poses) is found again: gender, weight and muscle back to within 0.05, the surface
    distance down to the floor that leaving half the vertices out sets."""
    from blanketgen.body.anny_fit import SURFACE_PHENOTYPES, conform
    from blanketgen.body.skeleton import SMPL_NEUTRAL_REST

    plain = anny_body.fit(SMPL_NEUTRAL_REST)
    known = {"gender": 0.2, "weight": 0.8, "muscle": 0.3}
    built = conform(anny_body, {**plain.phenotype, **known}, SMPL_NEUTRAL_REST - SMPL_NEUTRAL_REST[0])
    surface = anny_body.zero_pose_vertices(built)[::2]
    fit = anny_body.fit(SMPL_NEUTRAL_REST, surface)
    for k in SURFACE_PHENOTYPES:
        assert abs(fit.phenotype[k] - known[k]) < 0.05, (k, fit.phenotype)
    before, after = anny_body.surface_chamfer_m(plain, surface), anny_body.surface_chamfer_m(fit, surface)
    assert after < 0.5 * before, (before, after)
    assert after < 0.003  # the half of the vertices left out are 1-2 cm apart: a millimetre or two


def _toy_zero_pose(betas0):
    """The toy SMPL file's zero-pose mesh and joints (conftest.write_toy_smpl), worked out by
    hand: template plus beta 0 times its shape direction; joints average their octahedra."""
    from conftest import TPOSE

    offs = 0.03 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    v = np.concatenate([(TPOSE[:, None] + offs[None]).reshape(-1, 3), np.repeat(TPOSE[:1], 6890 - 144, axis=0)])
    shaped = v + betas0 * 0.05 * (v - v.mean(0))
    joints = shaped[:144].reshape(24, 6, 3).mean(1)
    return shaped - joints[0], joints - joints[0]


@pytest.fixture
def anny_with_toy_smpl(anny_body, tmp_path):
    """anny with the toy SMPL files (the same built model, its own fits), recording what
    each fit is given and fitting the skeleton only (the toy mesh is no body to shape to)."""
    import copy

    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    body = copy.copy(anny_body)
    body._fits, body._smpl = {}, SmplBody(tmp_path / "smpl")
    body.seen = []
    real_fit = body.fit

    def fit(skeleton, surface=None):
        body.seen.append((np.asarray(skeleton), surface))
        return real_fit(skeleton)

    body.fit = fit
    return body


def test_anny_with_smpl_files_is_shaped_by_each_subject_s_smpl_mesh(anny_with_toy_smpl):
    """With --smpl-dir and the anny body, anny is fitted to SMPL's mesh of the subject (their
    betas, zero pose, root joint at the origin, SMPL axes); without the sequence's joints, to
    SMPL's skeleton for those betas too; posed, anny's joints are that skeleton's."""
    body = anny_with_toy_smpl
    betas = np.zeros(10)
    betas[0] = 2.0
    posed = body.pose(np.zeros((1, 72)), betas, np.zeros((1, 3)))
    mesh, joints = _toy_zero_pose(2.0)
    ((skeleton, surface),) = body.seen
    np.testing.assert_allclose(surface, mesh, atol=1e-5)
    np.testing.assert_allclose(skeleton - skeleton[0], joints, atol=1e-5)
    # The frames agree: anny's zero-pose joints are SMPL's, relative to the root, the pivots
    # exactly; anny keeps its own toe and hand points, 1-4 mm and ~2 cm from SMPL's (README).
    ours = posed.joints[0] - posed.joints[0, 0]
    pivots = [j for j in range(22) if j not in (10, 11)]
    np.testing.assert_allclose(ours[pivots], joints[pivots], atol=1e-3)
    np.testing.assert_allclose(ours[[10, 11]], joints[[10, 11]], atol=5e-3)


def test_a_sequence_skeleton_that_is_not_smpl_s_for_the_betas_is_not_shaped_to_smpl_s_mesh(anny_with_toy_smpl, caplog):
    body = anny_with_toy_smpl
    _, joints = _toy_zero_pose(0.0)
    taller = joints * 1.1  # the sequence's subject: not what these betas give
    body.pose(np.zeros((1, 72)), np.zeros(10), np.zeros((1, 3)), joints_world=taller[None])
    ((skeleton, surface),) = body.seen
    assert surface is None and "fitted to the skeleton only" in caplog.text
    np.testing.assert_allclose(skeleton - skeleton[0], taller, atol=1e-6)
    body.pose(np.zeros((1, 72)), np.zeros(10), np.zeros((1, 3)), joints_world=joints[None] + 0.5)
    assert body.seen[-1][1] is not None  # the subject's own skeleton: shaped to the mesh


def test_the_factory_gives_anny_the_smpl_files_when_both_are_asked_for(tmp_path, monkeypatch):
    from blanketgen.body import anny_model
    from blanketgen.body.factory import make_body_model

    made = []
    monkeypatch.setattr(anny_model, "AnnyBody", lambda **kw: made.append(kw) or "anny")
    assert make_body_model("anny", tmp_path) == "anny" and made == [{"smpl_dir": tmp_path}]
    assert make_body_model("anny") == "anny" and made[-1] == {}


@pytest.mark.anny
def test_building_the_body_leaves_the_caller_s_torch_threads_alone():
    import torch

    from blanketgen.body.anny_model import AnnyBody

    before = torch.get_num_threads()
    torch.set_num_threads(3)  # not torch's default here, nor the workers' one thread
    try:
        AnnyBody()
        assert torch.get_num_threads() == 3
    finally:
        torch.set_num_threads(before)
