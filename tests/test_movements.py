"""The 8 BlanketSet movements do what the protocol (seed 5.3) says, checked on joints made
by the tests' own SMPL kinematics, lying on a bed whose up is world +Y."""

import numpy as np
import pytest

from blanketgen.body.skeleton import SMPL_NEUTRAL_REST
from blanketgen.study.movements import movement_poses

from conftest import smpl_fk

FPS, TIMING = 30.0, 1.0


def _joints(movement: int, timings: int = 4) -> np.ndarray:
    poses = movement_poses(movement, int(timings * FPS * TIMING), FPS, TIMING)
    return smpl_fk(poses, np.zeros((len(poses), 3)), SMPL_NEUTRAL_REST)


def _at(j: np.ndarray, timing: float) -> np.ndarray:
    return j[round(timing * FPS * TIMING)]


def test_foot_to_knee_puts_each_foot_on_the_other_knee_in_turn():
    j = _joints(1)
    assert np.linalg.norm(_at(j, 1)[7] - _at(j, 1)[5]) < 0.12  # left ankle at the right knee
    assert np.linalg.norm(_at(j, 3)[8] - _at(j, 3)[4]) < 0.12  # then the right at the left
    assert np.linalg.norm(_at(j, 0)[7] - _at(j, 0)[5]) > 0.3  # resting in between


def test_knee_bend_raises_the_knees_with_the_feet_on_the_bed():
    j = _joints(2)
    up = j[..., 1] - j[:, :1, 1]  # height above the pelvis
    assert np.ptp(up[:, [7, 8]], axis=0).max() < 0.02  # feet stay on the bed
    assert up[:, [4, 5]].max(0).min() > 0.2  # each knee comes up in turn
    assert (up[:, 4] > 0.2).any() and (up[:, 5] > 0.2).any() and not ((up[:, 4] > 0.2) & (up[:, 5] > 0.2)).any()


def test_swinging_legs_lie_on_the_side_and_swap_the_bent_knee():
    j = _joints(3, 2)
    assert abs(_at(j, 0)[1, 1] - _at(j, 0)[2, 1]) > 0.1  # hips one above the other
    bent = lambda f: np.linalg.norm(f[7] - f[1]) < 0.6  # ankle close to hip: knee bent
    assert bent(_at(j, 0)) and not bent(_at(j, 1))


def _segment_gap(a0, a1, b0, b1, n=50):
    t = np.linspace(0, 1, n)[:, None]
    return np.linalg.norm((a0 + t * (a1 - a0))[:, None] - (b0 + t * (b1 - b0))[None], axis=-1).min()


def test_hands_to_shoulders_crosses_the_arms_the_front_one_over_the_other():
    j = _joints(4)
    for k, front, back in ((1, (19, 21), (18, 20)), (3, (18, 20), (19, 21))):  # right in front, then left
        f = _at(j, k)
        assert np.linalg.norm(f[20] - f[17]) < 0.11 and np.linalg.norm(f[21] - f[16]) < 0.11
        assert f[list(front), 1].mean() > f[list(back), 1].mean() + 0.02  # the front forearm is higher
        assert _segment_gap(f[18], f[20], f[19], f[21]) > 0.03  # and they do not pass through each other


def _cos_at_elbow(f, shoulder, elbow, wrist):
    upper, fore = f[elbow] - f[shoulder], f[wrist] - f[elbow]
    return np.dot(upper, fore) / np.linalg.norm(upper) / np.linalg.norm(fore)


def test_torso_lean_lowers_the_side_of_the_bent_elbow_and_swaps():
    j = _joints(6, 2)
    for k, low, high, bent, straight in (
        (0, 17, 16, (17, 19, 21), (16, 18, 20)),
        (1, 16, 17, (16, 18, 20), (17, 19, 21)),
    ):
        f = _at(j, k)
        assert f[low, 1] < f[high, 1] - 0.05  # leaning toward that side
        assert (
            _cos_at_elbow(f, *bent) < 0.3 and _cos_at_elbow(f, *straight) > 0.9
        )  # one elbow bent (> 70 deg), the other near straight


def test_torso_lean_keeps_both_forearms_on_the_bed_and_the_hands_on_the_mattress():
    # 5.3.6: the bent arm's forearm lies on the bed, both hands on the sides. A forearm standing
    # up toward the camera held the whole blanket up like a tent pole and threw it over the head.
    j = _joints(6, 2)
    for k in (0, 1):
        f = _at(j, k)
        bed = f[:, 1].min()  # the lowest joint: the body's back lies on the bed
        assert (f[[18, 19, 20, 21], 1] - bed).max() < 0.06  # elbows and wrists at the bed's level
        middle = 0.5 * (f[15] + 0.5 * (f[7] + f[8]))
        assert np.abs(f[[20, 21], 0] - middle[0]).max() < 0.45  # within a 0.9 m mattress
        assert np.abs(f[20, 0] - middle[0]) == pytest.approx(np.abs(f[21, 0] - middle[0]), abs=0.03)  # symmetric


def test_belly_down_spread_faces_the_bed_and_spreads_arms_and_legs():
    j = _joints(5, 2)
    rest, spread = _at(j, 0), _at(j, 1)
    # "to the edges of the bed" (5.3.5), a 0.9 m hospital mattress: the arms, along the sides
    # at rest, open a little; the legs open wide; no wrist or ankle passes 0.45 m from the middle.
    assert np.linalg.norm(spread[20] - spread[21]) > np.linalg.norm(rest[20] - rest[21]) + 0.05
    assert np.linalg.norm(spread[7] - spread[8]) > np.linalg.norm(rest[7] - rest[8]) + 0.4
    middle = 0.5 * (spread[15] + 0.5 * (spread[7] + spread[8]))
    assert np.abs(spread[[7, 8, 20, 21], 0] - middle[0]).max() < 0.45
    # Face down: the toes (in front of the ankles) point into the bed.
    assert (rest[10, 1] - rest[7, 1]) < -0.05


def test_stretched_arms_go_up_then_out_to_a_t_pose():
    j = _joints(7)
    up, t = _at(j, 1), _at(j, 2)
    assert up[20, 1] - up[16, 1] > 0.4 and up[21, 1] - up[17, 1] > 0.4  # perpendicular to the bed
    assert abs(t[20, 1] - t[16, 1]) < 0.08 and t[20, 0] - t[16, 0] > 0.4  # out to the side


def test_feet_stretched_points_the_toes():
    j = _joints(8, 2)
    toe = lambda f: (f[10] - f[7]) / np.linalg.norm(f[10] - f[7])
    shin = lambda f: (f[7] - f[4]) / np.linalg.norm(f[7] - f[4])
    assert np.dot(toe(_at(j, 1)), shin(_at(j, 1))) > np.dot(toe(_at(j, 0)), shin(_at(j, 0))) + 0.5


@pytest.mark.parametrize(
    ("bad", "message"),
    [({"movement": 9}, "movement must be one of 1-8"), ({"movement": 2, "timing_s": 0.0}, "timing_s must be within")],
)
def test_movement_poses_name_the_bad_argument(bad, message):
    with pytest.raises(ValueError, match=message):
        movement_poses(**{"frames": 10, **bad})
