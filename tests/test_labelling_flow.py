"""labelling.recording and labelling.flow: a recording reads as frames whatever it is stored
as, bad ones are one line naming the file, and flow carries points on a known motion to
within 1 px (tracking, the prior's propagation and a correction's repropagation)."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest

from blanketgen.labelling.flow import propagate, repropagate, track
from blanketgen.labelling.recording import Recording, RecordingError
from blanketgen.labelling.store import JOINTS, AnnotationStore, Keypoint, Points, Source
from blanketgen.video import write_video

W, H, N = 160, 120, 24


def _texture(seed: int = 0, side: int = 420) -> np.ndarray:
    """A smooth random texture (grey, uint8): blobs of a few px, what LK needs to lock on."""
    rng = np.random.default_rng(seed)
    small = rng.uniform(0, 255, (side // 6, side // 6)).astype(np.float32)
    big = cv2.resize(small, (side, side), interpolation=cv2.INTER_CUBIC)
    return np.clip(cv2.GaussianBlur(big, (0, 0), 1.5), 0, 255).astype(np.uint8)


def _motion(f: int) -> np.ndarray:
    """The 2x3 affine taking texture px to frame f's px: a drift of (-1.7, 1.1) px a frame,
    a slow turn and a little zoom, all known exactly."""
    angle, scale = 0.4 * f, 1.0 + 0.003 * f
    m = cv2.getRotationMatrix2D((210.0, 210.0), angle, scale)
    m[:, 2] += (-130 - 1.7 * f, -150 + 1.1 * f)
    return m


def _frames() -> list[np.ndarray]:
    tex = _texture()
    return [
        np.repeat(cv2.warpAffine(tex, _motion(f), (W, H), flags=cv2.INTER_CUBIC)[..., None], 3, 2) for f in range(N)
    ]


def _truth(points0: np.ndarray, f: int) -> np.ndarray:
    """Where frame 0's points are in frame f, by the motion that made the frames."""
    inv = cv2.invertAffineTransform(_motion(0))
    tex = points0 @ inv[:, :2].T + inv[:, 2]
    m = _motion(f)
    return tex @ m[:, :2].T + m[:, 2]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    for i, rgb in enumerate(_frames()):
        cv2.imwrite(str(d / f"frame_{i:04d}.png"), rgb[..., ::-1])
    return d


POINTS = np.array([[95.0, 40.0], [80.5, 60.25], [120.0, 55.0], [100.0, 30.0]])  # inside the frame all along


def test_a_folder_and_a_video_read_as_the_same_frames(folder, tmp_path):
    write_video(tmp_path / "clip.mp4", _frames(), fps=25)
    with Recording.open(folder) as a, Recording.open(tmp_path / "clip.mp4") as b:
        assert len(a) == len(b) == N and a.size == b.size == (W, H)
        assert b.fps == pytest.approx(25) and a.fps == 30.0
        assert a.read(7).shape == (H, W, 3) and a.gray(7).shape == (H, W)
        assert np.abs(a.read(7).astype(int) - b.read(7)).mean() < 3  # near-lossless mp4


def test_flow_carries_points_on_a_known_motion_to_within_a_pixel(folder):
    with Recording.open(folder) as rec:
        xy, ok = track(rec, 0, POINTS, N - 1)
        assert xy.shape == (N, len(POINTS), 2) and ok.all()
        err = np.linalg.norm(xy - np.stack([_truth(POINTS, f) for f in range(N)]), axis=2)
        assert err.max() < 1.0, err.max(axis=0)
        back, ok_back = track(rec, N - 1, _truth(POINTS, N - 1), 0)  # backward, row 0 = the start
        assert ok_back.all() and np.linalg.norm(back[-1] - POINTS, axis=1).max() < 1.0


def test_a_point_that_loses_its_texture_is_flagged_and_stays_put(folder, tmp_path):
    frames = _frames()
    frames[5][:, :80] = 128  # the left half goes flat: nothing to track there
    d = tmp_path / "f"
    d.mkdir()
    for i, rgb in enumerate(frames):
        cv2.imwrite(str(d / f"{i:03d}.png"), rgb[..., ::-1])
    with Recording.open(d) as rec:
        xy, ok = track(rec, 0, np.array([[50.0, 40.0], [np.nan, np.nan], [130.0, 60.0]]), 10)
    assert ok[:5, 0].all() and not ok[5:, 0].any() and (xy[5:, 0] == xy[4, 0]).all()
    assert not ok[:, 1].any() and ok[:, 2].all()


def test_propagation_fills_unsure_frames_from_both_sides(folder):
    truth = np.stack([_truth(POINTS, f) for f in range(N)])
    xy = truth + np.random.default_rng(1).normal(0, 20, truth.shape)  # a model way off where unsure
    conf = np.full(truth.shape[:2], 0.1)
    conf[[0, N - 1]] = 0.9
    xy[[0, N - 1]] = truth[[0, N - 1]]
    with Recording.open(folder) as rec:
        out, c, carried = propagate(rec, xy, conf, threshold=0.5)
    assert carried[1:-1].all() and not carried[[0, -1]].any()
    assert np.linalg.norm(out - truth, axis=2).max() < 1.0
    assert c[N // 2].max() < c[1].min()  # confidence falls with the distance from a sure frame


def _store(tmp_path, rec, xy) -> AnnotationStore:
    t = len(xy)
    full = np.zeros((t, JOINTS, 2))
    full[:, : xy.shape[1]] = xy
    s = AnnotationStore.create(
        tmp_path / "a.sqlite", {"recording": str(rec.path), "frames": t, "width": W, "height": H, "fps": rec.fps}
    )
    s.write_points(
        Points(full, np.full((t, JOINTS), 0.2), np.full((t, JOINTS), "model", object), np.zeros((t, JOINTS), bool))
    )
    return s


def test_a_correction_moves_its_neighbours_up_to_the_next_keyframe_and_undo_takes_both_back(folder, tmp_path):
    truth = np.stack([_truth(POINTS, f) for f in range(N)])
    wrong = truth + 15.0
    with Recording.open(folder) as rec, _store(tmp_path, rec, wrong) as s:
        s.edit([Keypoint(18, 0, *truth[18, 0], 1.0, Source.MANUAL, True)])  # a later keyframe
        s.edit([Keypoint(4, 0, *truth[4, 0], 1.0, Source.MANUAL, False)])
        written = repropagate(s, rec, 4, 0)
        assert written == 4 + 13  # frames 0-3 and 5-17: not past the later keyframe
        p = s.points()
        assert (p.source[[4, 18], 0] == "manual").all() and (p.source[:4, 0] == "flow").all()
        assert (p.source[5:18, 0] == "flow").all()
        err = np.linalg.norm(p.xy[:19, 0] - truth[:19, 0], axis=1)
        assert err.max() < 1.0, err
        assert np.allclose(p.xy[19:, 0], wrong[19:, 0]) and not p.hidden[:18, 0].any()
        assert s.progress()["corrections"] == 2  # the propagation is not a correction of its own
        s.undo()
        p = s.points()
        assert np.allclose(p.xy[:18, 0], wrong[:18, 0]) and (p.source[:18, 0] == "model").all()
        assert p.source[18, 0] == "manual"


def test_a_correction_carries_at_most_the_span_each_way(folder, tmp_path, monkeypatch):
    """On a long recording a drag re-carries its neighbourhood only, so the page answers at once."""
    from blanketgen.labelling import flow

    monkeypatch.setattr(flow, "REPROPAGATE_SPAN", 3)
    truth = np.stack([_truth(POINTS, f) for f in range(N)])
    wrong = truth + 15.0
    with Recording.open(folder) as rec, _store(tmp_path, rec, wrong) as s:
        s.edit([Keypoint(8, 0, *truth[8, 0], 1.0, Source.MANUAL, False)])
        assert repropagate(s, rec, 8, 0) == 6  # frames 5-7 and 9-11
        p = s.points()
        assert (p.source[5:12, 0] != "model").all() and (p.source[[4, 12], 0] == "model").all()
        assert np.linalg.norm(p.xy[5:12, 0] - truth[5:12, 0], axis=1).max() < 1.0


@pytest.mark.parametrize("case", ["missing", "empty folder", "no frames", "not a video"])
def test_a_bad_recording_is_one_line_naming_the_file(tmp_path, case):
    path = tmp_path / "rec.mp4"
    if case == "empty folder":
        path = tmp_path / "frames"
        path.mkdir()
        (path / "notes.txt").write_text("no images here")
    elif case == "no frames":
        with av.open(str(path), mode="w") as c:
            s = c.add_stream("libx264", rate=25)
            s.width, s.height, s.pix_fmt = 64, 48, "yuv420p"
    elif case == "not a video":
        path.write_text("hello")
    with pytest.raises(RecordingError) as e:
        Recording.open(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_a_video_walked_backward_gives_the_frames_it_gives_forward(tmp_path, monkeypatch):
    from blanketgen.labelling import recording

    monkeypatch.setattr(recording, "BACK_BLOCK", 5)  # blocks smaller than the clip
    write_video(tmp_path / "clip.mp4", _frames(), fps=25)
    with Recording.open(tmp_path / "clip.mp4") as a:
        forward = [a.gray(i) for i in range(N)]
    with Recording.open(tmp_path / "clip.mp4") as b:
        backward = [b.gray(i) for i in reversed(range(N))][::-1]
    assert all((f == g).all() for f, g in zip(forward, backward, strict=True))
