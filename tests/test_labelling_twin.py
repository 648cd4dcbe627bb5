"""labelling.twin: time warps are recovered, by DTW on moving joints and by the protocol's
tempo on still ones, and the twin's keypoints land where the recording's joints are."""

from __future__ import annotations

import numpy as np
import pytest

from blanketgen.labelling.twin import Tempo, TwinError, dtw, path_to_index, similarity, tempo_index, transfer


def _trajectory(t: np.ndarray) -> np.ndarray:
    """A 2D path with distinct beats (T, 2): what a wrist does, as a function of phase."""
    return np.stack([np.sin(2 * np.pi * t) + 0.3 * np.sin(6 * np.pi * t), np.cos(2 * np.pi * 1.5 * t)], axis=1)


def test_dtw_recovers_a_known_time_warp():
    n, m = 90, 120
    warp = lambda u: u**1.4  # the twin's phase at the recording's phase u: slow then fast
    u = np.linspace(0, 1, n)
    a = _trajectory(warp(u))  # the recording, on a warped clock
    b = _trajectory(np.linspace(0, 1, m))  # the twin, on a steady one
    index = path_to_index(dtw(a, b), n)
    want = warp(u) * (m - 1)
    assert np.abs(index - want).max() < 2.0, np.abs(index - want).max()
    assert np.abs(index - np.arange(n) * (m - 1) / (n - 1)).max() > 10  # the warp is far from the identity


def test_dtw_ignores_missing_features():
    a = _trajectory(np.linspace(0, 1, 40))
    b = a.copy()
    a[5:10, 1] = np.nan
    assert path_to_index(dtw(a, b), 40) == pytest.approx(np.arange(40))


def test_tempo_puts_the_same_beat_on_the_same_frame():
    index = tempo_index(61, 30.0, Tempo(60, first_beat_s=0.5), 15.0, Tempo(120, first_beat_s=1.0))
    # recording frame 15 (0.5 s) is beat 0: the twin's 1.0 s = frame 15; frame 45 (1.5 s) is beat 1: twin 1.5 s
    assert index[15] == pytest.approx(15.0) and index[45] == pytest.approx(22.5)


def test_similarity_recovers_a_known_transform():
    rng = np.random.default_rng(0)
    src = rng.uniform(0, 100, (6, 2))
    a = np.deg2rad(20)
    r = 1.3 * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    dst = src @ r.T + [5.0, -7.0]
    m = similarity(src, dst, np.ones(6))
    assert m[:, :2] == pytest.approx(r) and m[:, 2] == pytest.approx([5.0, -7.0])


def _body(phase: np.ndarray, legs_move: bool, arms_move: bool) -> np.ndarray:
    """A lying body's COCO-17 keypoints over time (T, 17, 2): head at x 60, feet at x 200."""
    base = np.array(
        [[60, 50], [58, 47], [58, 53], [62, 45], [62, 55], [80, 40], [80, 60], [100, 35], [100, 65], [115, 35],
         [115, 65], [130, 43], [130, 57], [165, 43], [165, 57], [200, 43], [200, 57]], float
    )  # fmt: skip
    out = np.repeat(base[None], len(phase), axis=0)
    wave = np.sin(2 * np.pi * phase)
    if arms_move:
        out[:, [9, 10], 0] -= 25 * wave[:, None]
        out[:, [7, 8], 0] -= 10 * wave[:, None]
    if legs_move:
        out[:, [13, 14], 1] -= 20 * np.abs(wave)[:, None]
    return out


def test_the_twin_registered_by_the_visible_joints_lands_on_the_covered_ones():
    n, m = 80, 100
    rec_phase = np.linspace(0, 2, n) ** 1.2 / 2**0.2
    truth = _body(rec_phase, legs_move=True, arms_move=True)
    twin = _body(np.linspace(0, 2, m), legs_move=True, arms_move=True)
    a = np.deg2rad(3)
    r = 1.1 * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    twin = (twin - 100) @ r.T + 90  # the twin seen a little turned, nearer and shifted
    conf = np.ones((n, 17))
    conf[:, 11:] = 0.1  # the blanket: the model is unsure of the hips and legs
    seen_xy = truth.copy()
    seen_xy[:, 11:] += 30  # and wrong there
    tr = transfer(seen_xy, conf, twin, np.ones((m, 17)), 0.5, 30.0, 30.0)
    assert tr.method == "dtw" and tr.joints == list(range(11))
    err = np.linalg.norm(tr.xy[:, 11:] - truth[:, 11:], axis=2)
    assert err.max() < 2.0, err.max()


def test_still_visible_joints_align_by_tempo_when_a_plan_gives_it():
    fps = 30.0
    rec_t, twin_t = np.arange(91) / fps, np.arange(61) / fps  # 2 beats each, both ends included
    truth = _body(rec_t * 40 / 60, legs_move=True, arms_move=False)  # 40 bpm: one beat a phase unit
    twin = _body(twin_t * 60 / 60, legs_move=True, arms_move=False)  # 60 bpm
    conf = np.ones((91, 17))
    conf[:, 1:] = 0.1  # the nose alone shows: nothing to register by
    with pytest.raises(TwinError, match="at least 2"):
        transfer(truth, conf, twin, np.ones((61, 17)), 0.5, fps, fps, (Tempo(40), Tempo(60)))
    conf[:, :7] = 1.0  # a full blanket: the head and shoulders show, and do not move
    tr = transfer(truth, conf, twin, np.ones((61, 17)), 0.5, fps, fps, (Tempo(40), Tempo(60)))
    assert tr.method == "tempo"
    assert np.linalg.norm(tr.xy[:, 13:15] - truth[:, 13:15], axis=2).max() < 0.5  # between the twin's frames
