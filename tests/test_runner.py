"""The augment job with stand-in simulator and renderer: what the runner decides, fast."""

import json
import pickle

import numpy as np
import pytest

from blanketgen.config import BlanketGenConfig
from blanketgen.runner.augment import Augmenter


class Recorder:
    """A simulator that keeps the blanket at rest, or pushes it into the body from a frame on."""

    def __init__(self, sink_from=None):
        self.jobs, self.sink_from = [], sink_from

    def simulate(self, job, on_frame=None):
        self.jobs.append(job)
        out = []
        rest = job.blankets[0].rest_vertices
        for i in range(job.frames):
            v = rest.astype(np.float32)
            if self.sink_from is not None and i >= self.sink_from:
                body = job.colliders[0].vertices[(i + 1) * job.substeps - 1]
                v = np.repeat(body.mean(0, keepdims=True), len(v), axis=0)  # deep inside the body
            v = v.copy()[None]
            if on_frame is not None and not on_frame(i, v):
                break
            out.append(v)
        return np.stack(out) if out else np.zeros((0, 1) + rest.shape, np.float32)


class Blank:
    def render(self, job, frames):
        for _ in frames:
            yield np.zeros((job.intrinsics.height, job.intrinsics.width, 4), np.float32)


@pytest.fixture
def smpl_body(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    return SmplBody(tmp_path / "smpl")


def _run(tmp_path, smpl_body, sim, overrides=None, out="out", **fixture):
    from conftest import toy_smpl_config, write_fixture

    root = tmp_path / "pw3d"
    write_fixture(root, size=(48, 64), **fixture)
    cfg = toy_smpl_config(tmp_path / "smpl", **(overrides or {}))
    result = Augmenter(cfg, body=smpl_body, simulator=sim, renderer=Blank()).run(root, tmp_path / out, ("train",))
    return result


class Batcher(Recorder):
    """A backend that batches (simulate.base.BatchClothSimulator): records each call's size."""

    def __init__(self):
        super().__init__()
        self.batches = []

    def batch_conflict(self, jobs):
        return None

    def simulate_batch(self, jobs, callbacks=None):
        self.batches.append(len(jobs))
        return [self.simulate(j, c) for j, c in zip(jobs, callbacks, strict=True)]


def test_batch_segments_hands_several_subjects_segments_to_the_backend_at_once_with_the_same_output(
    tmp_path, smpl_body
):
    alone, batched = Recorder(), Batcher()
    a = _run(tmp_path, smpl_body, alone, n_frames=6, subjects=2, out="alone")
    b = _run(tmp_path, smpl_body, batched, {"cloth.batch_segments": 3}, n_frames=6, subjects=2, out="batched")
    # Two subjects' chains, one segment of each at a time: pairs, never three.
    assert batched.batches and set(batched.batches) == {2}
    assert len(batched.jobs) == len(alone.jobs) == 2 * len(batched.batches)
    assert [s.task_id for s in a.segments] == [s.task_id for s in b.segments]  # the same config hash
    for name in ("segments.json", "json/3DPW_train.json"):
        x, y = (json.loads((tmp_path / d / name).read_text()) for d in ("alone", "batched"))
        assert x == y, name


class PickyBatcher(Batcher):
    """Batches anything but subject 2's segments (as newton refuses a walker that takes more
    solver steps than the others)."""

    def batch_conflict(self, jobs):
        subjects = [j.blankets[0].subject for j in jobs]
        return "subject 2 steps otherwise" if 2 in subjects and len(set(subjects)) > 1 else None


@pytest.mark.slow  # several seconds: worker processes or a whole run
def test_a_batch_that_cannot_share_one_model_is_split_into_the_groups_that_can(tmp_path, smpl_body):
    alone, picky = Recorder(), PickyBatcher()
    a = _run(tmp_path, smpl_body, alone, n_frames=4, subjects=3, out="alone")
    b = _run(tmp_path, smpl_body, picky, {"cloth.batch_segments": 3}, n_frames=4, subjects=3, out="picky")
    # Three subjects' chains, one segment each: subjects 0 and 1 together, subject 2 alone.
    assert picky.batches == [2] and len(picky.jobs) == len(alone.jobs) == 3
    assert [s.task_id for s in a.segments] == [s.task_id for s in b.segments]
    for name in ("segments.json", "json/3DPW_train.json"):
        x, y = (json.loads((tmp_path / d / name).read_text()) for d in ("alone", "picky"))
        assert x == y, name


def test_60hz_poses_move_the_collider_between_frames(tmp_path, smpl_body):
    sim = Recorder()
    _run(tmp_path, smpl_body, sim, n_frames=4, limb_flick=0.3)
    job = sim.jobs[0]
    body = job.colliders[0].vertices
    assert job.substeps == 2 and len(body) == 8 and job.frames == 4 and job.fps == 30.0
    ankle = slice(6 * 7, 6 * 8)  # the toy model's left-ankle octahedron
    at_frame_1, before_frame_1 = body[3][ankle], body[2][ankle]
    # In the 60 Hz sample the knee is bent 0.3 rad: the ankle is away from where 30 Hz puts it.
    assert np.linalg.norm(before_frame_1 - at_frame_1, axis=1).min() > 0.1
    assert np.allclose(body[0], body[1])  # first frame: nothing before it


def test_30hz_when_the_sequence_has_no_60hz_poses(tmp_path, smpl_body):
    sim = Recorder()
    _run(tmp_path, smpl_body, sim, n_frames=3)
    assert sim.jobs[0].substeps == 1 and len(sim.jobs[0].colliders[0].vertices) == 3


def test_a_forced_penetration_cuts_the_segment_with_its_reason(tmp_path, smpl_body):
    # The toy body's parts are 3 cm octahedra, so "deep" here is past 1 cm.
    result = _run(tmp_path, smpl_body, Recorder(sink_from=2), {"qc.max_penetration_m": 0.01}, n_frames=6)
    first = result.segments[0]
    assert (first.start, first.end, first.reason) == (0, 2, "blanket_inside_body_or_bed")
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["totals"]["ended_by"]["blanket_inside_body_or_bed"] >= 1
    db = json.loads((tmp_path / "out" / "json" / "3DPW_train.json").read_text())
    assert 2 not in {im["source_frame"] for im in db["images"] if im["video"] == first.video}
    # No two videos share an original frame.
    frames = [f for s in result.segments for f in range(s.start, s.end)]
    assert len(frames) == len(set(frames))


def test_a_limb_too_fast_for_the_solver_cuts_the_video(tmp_path, smpl_body):
    # A 90-degree knee flick within 1/60 s moves the ankle at ~30 m/s, past the 13.5 m/s
    # the collider shell can follow at 60 Hz: every frame after the first is cut.
    result = _run(tmp_path, smpl_body, Recorder(), n_frames=4, limb_flick=np.pi / 2)
    assert [(s.start, s.end) for s in result.segments] == [(0, 1)]
    assert result.report["totals"]["dropped"]["body_too_fast"] == 3


def test_the_2d_self_check_is_reported_and_a_convention_error_stops_the_run_before_simulating(tmp_path, smpl_body):
    from blanketgen.datasets.pw3d import DatasetError

    from conftest import write_fixture

    result = _run(tmp_path, smpl_body, Recorder(), n_frames=4)
    seq = result.report["splits"]["train"]["sequences"]["fixture_seq"]
    # The fixture's detections scatter 8 px at 1920 around the joints: 0.27 px at 64 px.
    assert 0.05 < seq["pose2d_offset_px"] < 0.6
    root = tmp_path / "bad"
    pkl = write_fixture(root, n_frames=4, size=(48, 64))
    data = pickle.loads(pkl.read_bytes(), encoding="latin1")
    data["poses2d"][0][:, 0] = 48 - data["poses2d"][0][:, 0]  # detections mirrored: x measured from the right
    pkl.write_bytes(pickle.dumps(data, protocol=2))
    sim = Recorder()
    cfg = BlanketGenConfig().with_overrides(body_model="smpl", smpl_dir=str(tmp_path / "smpl"))
    with pytest.raises(DatasetError, match=r"fixture_seq subject 0: .* median [0-9.]+ px from the sequence's poses2d"):
        Augmenter(cfg, body=smpl_body, simulator=sim, renderer=Blank()).run(root, tmp_path / "out2", ("train",))
    assert sim.jobs == []  # nothing was simulated


class Aside(Recorder):
    """The blanket hangs 3 m beside the subject: near enough not to count as fallen off
    (the runs here allow 5 m), over none of the person."""

    def simulate(self, job, on_frame=None):
        for i in range(job.frames):
            v = job.blankets[0].rest_vertices.astype(np.float32) + np.float32([3.0, 0.0, 0.0])
            if not on_frame(i, v[None]):
                break


def test_a_blanket_over_none_of_its_subject_is_not_an_augmentation(tmp_path, smpl_body):
    result = _run(tmp_path, smpl_body, Aside(), n_frames=3)
    assert {s.reason for s in result.segments} == {"blanket_not_over_subject"}
    assert all(s.frames == 0 for s in result.segments) and result.frames == 0
    kept = _run(tmp_path / "covered", smpl_body, Recorder(), n_frames=3)  # the blanket at rest, in front: kept
    assert kept.segments[0].reason == "end_of_valid_frames" and kept.frames == 3


def test_a_batch_takes_no_more_than_its_share_when_other_workers_wait():
    from types import SimpleNamespace

    from blanketgen.runner.schedule import Scheduler
    from blanketgen.runner.tasks import RenderTask, SegmentRef, SimulateBatchTask, SimulateTask

    def sim(k):
        return SimulateTask(SegmentRef(f"s{k}", "o", "r", "p", "train", k, 0, 4, k))

    cfg = BlanketGenConfig().with_overrides(**{"cloth.batch_segments": 4})
    sched = Scheduler(cfg, "h", None, SimpleNamespace(capacity=2), None, None, None, None)
    render = RenderTask(sim(9).segment, (0, 2), "v")
    sched.queue = [sim(0), render, sim(1), sim(2), sim(3), sim(4)]
    first = sched._take(free=2)  # 5 simulations for 2 free workers: 3 and 2, not 4 and 1
    assert isinstance(first, SimulateBatchTask) and [r.id for r in first.segments] == ["s0", "s1", "s2"]
    assert sched.queue == [render, sim(3), sim(4)]  # a render task is never taken along
    assert sched._take(free=1) == render
    second = sched._take(free=1)
    assert [r.id for r in second.segments] == ["s3", "s4"] and sched.queue == []
    one = BlanketGenConfig()  # batch_segments 1: one task, one segment
    sched = Scheduler(one, "h", None, SimpleNamespace(capacity=1), None, None, None, None)
    sched.queue = [sim(0), sim(1)]
    assert sched._take(free=1) == sim(0)


def _sights(pkl):
    """Per frame, the unit line of sight from the camera centre (the extrinsics inverted) to
    subject 0's pelvis (the sequence's jointPositions), as written in the sequence file."""
    seq = pickle.loads(pkl.read_bytes(), encoding="latin1")
    centres = np.stack([np.linalg.inv(E)[:3, 3] for E in np.asarray(seq["cam_poses"])])
    sight = np.asarray(seq["jointPositions"][0]).reshape(len(centres), 24, 3)[:, 0] - centres
    return sight / np.linalg.norm(sight, axis=1, keepdims=True)


def test_a_camera_circling_the_subject_ends_the_segment_and_the_next_starts_at_once_facing_it(tmp_path, smpl_body):
    # The fixture's camera circles the subject by ~7.5 degrees a frame: past 25 degrees the
    # bed, placed facing the first frame's camera, is seen too much edge on.
    limit = 25.0
    over = {"qc.max_view_turn_deg": limit, "schedule.min_segment_stride": 48}
    sim = Recorder()
    result = _run(tmp_path, smpl_body, sim, over, n_frames=12, pan_deg=10.0)
    pkl = tmp_path / "pw3d" / "sequenceFiles" / "train" / "fixture_seq.pkl"
    sights = _sights(pkl)
    expected, start = [], 0
    while start < 12:  # the segments the limit makes, walked here from the raw cameras
        turned = np.degrees(np.arccos(np.clip(sights @ sights[start], -1, 1)))
        beyond = np.nonzero(turned[start:] > limit)[0]
        end = start + int(beyond[0]) if len(beyond) else 12
        expected.append((start, end))
        start = end
    assert len(expected) >= 3  # the scene does turn past the limit, more than once
    assert [(s.start, s.end) for s in result.segments] == expected
    assert [s.reason for s in result.segments] == ["view_turned"] * (len(expected) - 1) + ["end_of_valid_frames"]
    assert result.frames == 12  # not a frame lost to the restart stride (48 here)
    # Each new segment's bed faces its own first frame's camera: gravity along that line of sight.
    for job, (a, _) in zip(sim.jobs, expected, strict=True):
        assert np.degrees(np.arccos(np.clip(job.plan.normal @ sights[a], -1, 1))) < 1.0
    never = {**over, "qc.max_view_turn_deg": 180.0, "schedule.settle_frames": 4}  # a restart after 4 frames kept
    always = _run(tmp_path / "never", smpl_body, Recorder(), never, n_frames=12, pan_deg=10.0)
    # Without the limit the first blanket goes on until it covers (almost) none of the person
    # (~80 degrees round); the next bed faces the camera again, and no frame is lost.
    reasons = [s.reason for s in always.segments]
    assert reasons[0] == "blanket_not_over_subject" and reasons[-1] == "end_of_valid_frames"
    assert always.segments[0].end < 12 and always.segments[1].start == always.segments[0].end and always.frames == 12
