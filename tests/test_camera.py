import numpy as np
from scipy.spatial.transform import Rotation

from blanketgen.camera import (
    Intrinsics,
    blender_camera_matrix,
    camera_center,
    pin_extrinsics,
    project,
    smpl_to_camera,
    world_to_camera,
)
from blanketgen.datasets.pw3d import list_sequences, read_sequence

from conftest import DETECTION_NOISE_PX_AT_1920, opencv_project


def test_joints_project_onto_the_fixtures_2d_ground_truth(fixture_root):
    ((split, path),) = list_sequences(fixture_root)
    seq = read_sequence(path, split, fixture_root)
    K = Intrinsics.from_matrix(seq.cameras.K[0], *seq.image_size)
    j = seq.subjects[0].joints_world
    # Through the pinned scene the dissertation builds: subject at the origin, camera moved.
    root = j[:, 0]
    E = pin_extrinsics(seq.cameras.extrinsics, root)
    uv = project(np.stack([world_to_camera(j[i] - root[i], E[i]) for i in range(len(E))]), K)
    assert (
        np.abs(uv - [opencv_project(j[i], seq.cameras.K[i], seq.cameras.extrinsics[i]) for i in range(len(j))]).max()
        < 1e-6
    )  # the fixture's own projection
    gt = seq.subjects[0].poses2d  # (N, 3, 18) OpenPose layout, with detection noise and misses
    sigma = DETECTION_NOISE_PX_AT_1920 * max(seq.image_size) / 1920
    for op, smpl in ((12, 4), (0, 15), (9, 5)):  # left knee, nose ~ head, right knee
        seen = gt[:, 2, op] > 0.3
        assert seen.sum() >= 3 and np.abs(uv[seen, smpl] - gt[seen, :2, op]).max() < 6 * sigma


def test_blender_matrix_is_the_inverse_extrinsic_with_flipped_axes():
    E = np.eye(4)
    E[:3, :3] = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix()
    E[:3, 3] = [0.3, -0.2, 2.0]
    M = blender_camera_matrix(E)
    assert np.allclose(M[:3, 3], camera_center(E))
    # Blender's camera looks down its local -Z: that is OpenCV's +Z (the optical axis).
    assert np.allclose(M[:3, :3] @ [0, 0, -1], E[2, :3])
    assert np.allclose(M[:3, :3] @ [0, 1, 0], -E[1, :3])  # Blender up = OpenCV -y


def test_smpl_translation_to_camera_rotates_about_the_root_joint():
    rng = np.random.default_rng(1)
    E = np.eye(4)
    E[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    E[:3, 3] = rng.normal(size=3)
    orient, trans, J0 = rng.normal(size=3) * 0.5, rng.normal(size=3), np.array([0.0, -0.24, 0.03])
    o_cam, t_cam = smpl_to_camera(orient, trans, J0, E)
    # A body point x (relative to J0 in the rest frame) lands at R_g x + J0 + trans in the world.
    x = rng.normal(size=3)
    world = Rotation.from_rotvec(orient).apply(x) + J0 + trans
    cam = Rotation.from_rotvec(o_cam).apply(x) + J0 + t_cam
    assert np.allclose(world_to_camera(world, E), cam)


def test_resized_intrinsics_keep_the_same_rays():
    K = Intrinsics(1000.0, 1000.0, 539.5, 959.5, 1080, 1920)
    S = K.scaled(270, 480)
    p = np.array([0.1, -0.2, 3.0])
    assert np.allclose((project(p, K) + 0.5) / 4.0 - 0.5, project(p, S))


def test_short_camera_gaps_are_interpolated_and_long_ones_cut():
    from blanketgen.camera import interpolate_gaps

    n = 12
    E = np.tile(np.eye(4), (n, 1, 1))
    for i in range(n):
        E[i, :3, :3] = Rotation.from_euler("y", 10 * i, degrees=True).as_matrix()
        E[i, :3, 3] = -E[i, :3, :3] @ np.array([0.1 * i, 1.0, 0.0])  # centre moves along x
    valid = np.ones(n, bool)
    valid[[3, 4]] = False  # short gap
    valid[7:11] = False  # long gap
    broken = E.copy()
    broken[~valid] = np.eye(4) * 7  # garbage where invalid
    track, usable, interp = interpolate_gaps(broken, valid, max_gap=3)
    assert usable.tolist() == [True] * 7 + [False] * 4 + [True]
    assert interp.tolist() == [False] * 3 + [True, True] + [False] * 7
    assert np.allclose(track[3:5], E[3:5], atol=1e-9)  # constant-rate motion is recovered exactly
    assert np.allclose(track[valid], E[valid])
