"""The 8 BlanketSet movements as generated (seed section 5.3), checked on SMPL's forward
kinematics of the generated poses: one test per movement, in the protocol's words."""

import numpy as np
import pytest

from blanketgen.body.skeleton import forward_kinematics
from blanketgen.synth.motion import mirror, recording_motion

BPM = 60  # one timing = 1 s = 30 video frames


def joints(motion) -> np.ndarray:
    """(n, 24, 3) world joints (Y up, lying on the bed) at the video's 30 Hz."""
    return forward_kinematics(motion.poses, np.zeros((len(motion.poses), 3)))


def beats(motion) -> np.ndarray:
    """Video frame of every beat 0..20 (the pose arrived at after each change)."""
    return np.round(np.arange(motion.timings + 1) * motion.timing_s * 30).astype(int)


def up(j: np.ndarray, k: int) -> np.ndarray:
    return j[:, k, 1]


def test_every_recording_is_20_timings_long_at_its_bpm_and_varies_with_the_seed():
    for bpm in (30, 75, 120):
        m = recording_motion(2, bpm, seed=0)
        assert m.timings == 20 and len(m.poses) == round(20 * 60 / bpm * 30) + 1
    a, b = recording_motion(2, 60, seed=0).poses, recording_motion(2, 60, seed=1).poses
    assert 0 < np.abs(a - b).max() < 0.4  # the same movement, each repetition a little different
    with pytest.raises(ValueError, match="bpm must be in 30-120"):
        recording_motion(2, 20)


def test_foot_to_knee_left_foot_on_right_knee_then_rest_then_the_other():
    m = recording_motion(1, BPM, seed=3)
    j, b = joints(m), beats(m)
    l_on_r = np.linalg.norm(j[:, 7] - j[:, 5], axis=1)  # left ankle to right knee
    r_on_l = np.linalg.norm(j[:, 8] - j[:, 4], axis=1)
    for k in range(21):
        phase = k % 4
        assert (l_on_r[b[k]] < 0.2) == (phase == 1), k
        assert (r_on_l[b[k]] < 0.2) == (phase == 3), k
    assert l_on_r[b[0]] > 0.35 and r_on_l[b[2]] > 0.35  # at rest the feet are far from the knees


def test_knee_bend_the_knee_heights_alternate_once_per_timing():
    m = recording_motion(2, BPM, seed=3)
    j, b = joints(m), beats(m)
    lead = np.sign(up(j, 5)[b] - up(j, 4)[b])  # +1: the right knee is the higher (bent) one
    assert lead[0] == 1  # starts with the right knee bent
    assert (lead[1:] == -lead[:-1]).all()
    assert (np.abs(up(j, 5)[b] - up(j, 4)[b]) > 0.2).all()
    feet = np.minimum(up(j, 7), up(j, 8))
    assert np.ptp(feet) < 0.12  # the feet stay near the bed


def test_swinging_legs_on_a_side_drawn_from_the_seed_legs_swapping_each_timing():
    sides = {recording_motion(3, BPM, seed=s).side for s in range(8)}
    assert sides == {"left", "right"}
    for side in ("left", "right"):
        m = recording_motion(3, BPM, seed=0, side=side)
        j, b = joints(m), beats(m)
        hips = j[:, 1] - j[:, 2]  # right hip -> left hip
        assert (np.abs(hips[:, 1]) > 0.8 * np.linalg.norm(hips, axis=1)).all()  # pelvis on its side the whole time
        assert np.sign(hips[0, 1]) == (1 if side == "right" else -1)  # lying on the right: left hip up
        bend = np.array([_angle(j[b, 1], j[b, 4], j[b, 7]), _angle(j[b, 2], j[b, 5], j[b, 8])])  # knee angles, degrees
        bent = np.argmin(bend, axis=0)  # which knee is the bent one at each beat
        assert (bent[1:] != bent[:-1]).all()
        assert (bend.min(axis=0) < 115).all() and (bend.max(axis=0) > 160).all()  # ~90 degrees against stretched


@pytest.mark.parametrize("seed", range(4))
def test_hands_to_shoulders_right_arm_in_front_then_rest_then_left_in_front(seed):
    m = recording_motion(4, BPM, seed=seed)
    j, b = joints(m), beats(m)
    forearm_y = 0.5 * (j[:, 18:20, 1] + j[:, 20:22, 1])  # (n, 2): left, right forearm middles' heights
    for k in range(21):
        on = np.linalg.norm(j[b[k], 20] - j[b[k], 17]) < 0.2 and np.linalg.norm(j[b[k], 21] - j[b[k], 16]) < 0.2
        assert on == (k % 2 == 1), k
        if k % 4 in (1, 3):
            right_in_front = forearm_y[b[k], 1] > forearm_y[b[k], 0]  # in front: nearer the camera above
            assert right_in_front == (k % 4 == 1), k


def test_belly_down_spread_facing_down_arms_and_legs_out_every_other_timing():
    m = recording_motion(5, BPM, seed=3)
    j, b = joints(m), beats(m)
    chest = j[:, 12] - j[:, 0]
    left = j[:, 1] - j[:, 2]
    front = np.cross(left, chest)  # the body's front (SMPL +Z)
    assert (front[:, 1] < -0.5 * np.linalg.norm(front, axis=1)).all()  # facing the mattress
    up_rest = joints(recording_motion(2, BPM, seed=3))
    assert (
        (j[:, 15] - j[:, 0]) @ (up_rest[0, 15] - up_rest[0, 0]) > 0
    ).all()  # the head at the bed's head, as lying face up
    feet_apart = np.linalg.norm(j[b, 7] - j[b, 8], axis=1)
    hands_apart = np.linalg.norm(j[b, 20] - j[b, 21], axis=1)
    spread = np.arange(21) % 2 == 1
    assert feet_apart[spread].min() > feet_apart[~spread].max() + 0.15
    assert hands_apart[spread].min() > hands_apart[~spread].max()  # out from the sides, a little
    assert hands_apart[spread].mean() > hands_apart[~spread].mean() + 0.05
    # "to the edges of the bed": the synthetic scene's 0.9 m mattress (synth.source), centred
    # on the body's long axis; wrists and ankles reach within 15 cm of its edges, never past.
    for seed in range(4):
        other = recording_motion(5, BPM, seed=seed)
        j, b = joints(other), beats(other)
        axis = j[0, 15] - 0.5 * (j[0, 7] + j[0, 8])
        axis /= np.linalg.norm(axis)
        side = np.cross(axis, [0.0, 1.0, 0.0])
        centre = 0.5 * (j[0, 15] + 0.5 * (j[0, 7] + j[0, 8]))
        lateral = np.abs((j[:, [7, 8, 20, 21]] - centre) @ side)
        assert lateral.max() < 0.45, seed
        assert lateral[b][spread].min() > 0.30, seed


def test_torso_lean_switches_sides_every_timing():
    m = recording_motion(6, BPM, seed=3)
    j, b = joints(m), beats(m)
    roll = j[b, 16, 1] - j[b, 17, 1]  # left shoulder above the right: leaning on the right
    assert (np.sign(roll[1:]) == -np.sign(roll[:-1])).all() and (np.abs(roll) > 0.05).all()
    elbows = np.array([_angle(j[b, 16], j[b, 18], j[b, 20]), _angle(j[b, 17], j[b, 19], j[b, 21])])
    assert (np.argmin(elbows, axis=0) == (roll > 0)).all()  # the elbow on the lower side is the bent one


def test_stretched_arms_up_then_t_pose_then_up_then_down():
    m = recording_motion(7, BPM, seed=3)
    j, b = joints(m), beats(m)
    shoulder_y = 0.5 * (up(j, 16) + up(j, 17))
    wrist_y = 0.5 * (up(j, 20) + up(j, 21))
    width = np.linalg.norm(j[:, 20] - j[:, 21], axis=1)
    for k in range(21):
        f = b[k]
        phase = k % 4
        if phase in (1, 3):
            assert wrist_y[f] - shoulder_y[f] > 0.4, k  # perpendicular to the bed
        elif phase == 2:
            assert abs(wrist_y[f] - shoulder_y[f]) < 0.15 and width[f] > 1.2, k  # T-pose
        else:
            assert abs(wrist_y[f] - shoulder_y[f]) < 0.15 and width[f] < 0.8, k  # along the sides
    elbows = np.array([_angle(j[:, 16], j[:, 18], j[:, 20]), _angle(j[:, 17], j[:, 19], j[:, 21])])
    assert elbows.min() > 150  # stretched throughout


def test_feet_stretched_only_the_ankles_move():
    m = recording_motion(8, BPM, seed=3)
    j, b = joints(m), beats(m)
    still = [k for k in range(24) if k not in (10, 11)]  # the toes ride on the ankles' rotation
    assert np.ptp(j[:, still], axis=0).max() < 1e-9
    p = m.poses.reshape(-1, 24, 3)
    assert np.ptp(p[:, [k for k in range(24) if k not in (7, 8)]], axis=0).max() < 1e-12
    toe_y = up(j, 10)
    stretched = np.arange(21) % 2 == 1
    assert toe_y[b[stretched]].max() < toe_y[b[~stretched]].min() - 0.05  # pointed feet: toes toward the bed


def test_mirror_is_an_involution_and_swaps_the_sides():
    p = np.random.default_rng(0).normal(size=(24, 3))
    assert np.allclose(mirror(mirror(p)), p)
    j, jm = (forward_kinematics(x.reshape(1, 72), np.zeros((1, 3)))[0] for x in (p, mirror(p)))
    assert np.allclose(
        jm[[2, 1, 5, 4]] * [-1, 1, 1], j[[1, 2, 4, 5]], atol=0.02
    )  # SMPL's skeleton is symmetric to 1 cm


def _angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The angle at b (degrees) of a-b-c, per row."""
    u, v = a - b, c - b
    cos = (u * v).sum(-1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))
