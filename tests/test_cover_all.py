"""--cover all: every subject with a usable pose under its own blanket, one video per
segment, the segment ending where any covered subject's usable run ends."""

import json
import pickle

import numpy as np
import pytest

from blanketgen.config import BlanketGenConfig
from blanketgen.runner.augment import Augmenter

from conftest import write_fixture
from test_runner import Blank


class RestAll:
    """Every blanket stays at rest (in front of its subject)."""

    def __init__(self):
        self.jobs = []

    def simulate(self, job, on_frame=None):
        self.jobs.append(job)
        for i in range(job.frames):
            if not on_frame(i, np.stack([b.rest_vertices.astype(np.float32) for b in job.blankets])):
                break


@pytest.mark.slow  # several seconds: worker processes or a whole run
def test_every_usable_subject_gets_its_own_blanket_until_one_of_them_leaves(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    pkl = write_fixture(tmp_path / "pw3d", n_frames=6, size=(48, 64), subjects=2)
    data = pickle.loads(pkl.read_bytes(), encoding="latin1")
    data["campose_valid"][1] = np.array([1, 1, 1, 1, 0, 0], bool)  # subject 1 unregistered from frame 4
    pkl.write_bytes(pickle.dumps(data, protocol=2))
    cfg = BlanketGenConfig().with_overrides(
        **{
            "body_model": "smpl",
            "smpl_dir": str(tmp_path / "smpl"),
            "cover": "all",
            "qc.falloff_distance_m": 5.0,
            "schedule.min_segment_stride": 2,
            "camera.max_gap_frames": 0,
        }
    )
    sim = RestAll()
    result = Augmenter(cfg, body=SmplBody(tmp_path / "smpl"), simulator=sim, renderer=Blank()).run(
        tmp_path / "pw3d", tmp_path / "out", ("train",)
    )
    assert [(j.frames, [b.subject for b in j.blankets]) for j in sim.jobs] == [(4, [0, 1]), (2, [0])]
    assert [c.subject for c in sim.jobs[0].colliders] == [0, 1]  # every body collides with every blanket
    first, second = result.segments
    assert (first.video, first.start, first.end, first.person_id) == ("fixture_seq_all_f00000", 0, 4, -1)
    assert first.covered == (0, 1) and first.outcome.reasons == {
        "0": "another_subject_ended",
        "1": "end_of_valid_frames",
    }
    assert (second.video, second.start, second.end, second.covered) == ("fixture_seq_all_f00004", 4, 6, (0,))
    assert result.report["totals"]["frames_written"] == 4 * 2 + 2  # subject-frames
    db = json.loads((tmp_path / "out" / "json" / "3DPW_train.json").read_text())
    by_video = {}
    for im in db["images"]:
        by_video.setdefault(im["video"], []).append(im)
    assert len(by_video["fixture_seq_all_f00000"]) == 4 and all(
        im["covered"] == [0, 1] for im in by_video["fixture_seq_all_f00000"]
    )
    people = {(a["image_id"], a["person_id"]) for a in db["annotations"]}
    assert len(people) == 4 * 2 + 2  # subject 1 is not annotated where its pose is not registered
    # The bed spans both people and each blanket lies over its own subject.
    plan, (b0, b1) = sim.jobs[0].plan, sim.jobs[0].blankets
    for c in sim.jobs[0].colliders:  # every person's first-frame footprint lies on the bed
        local = (c.vertices[0] - plan.bed.origin) @ plan.bed.axes.T
        assert (np.abs(local[:, 0]) <= plan.bed_size[0] / 2).all() and (
            np.abs(local[:, 1]) <= plan.bed_size[1] / 2
        ).all()
        assert (local[:, 2] < 0).all()  # and in front of it, toward the camera
    for blanket, (_, verts, _) in zip((b0, b1), [(0, c.vertices, 0) for c in sim.jobs[0].colliders], strict=True):
        centre, body = blanket.rest_vertices.mean(0), verts[0].mean(0)
        assert np.linalg.norm((centre - body)[[0, 2]]) < 0.6
