"""Every output format through its registered writer and reader (write -> read -> equal),
and the runner's task records through their one serialisation."""

import json

import numpy as np
import pytest

from blanketgen.annotate import coco, records
from blanketgen.annotate.formats import FORMATS, RunDocs, read_people
from blanketgen.annotate.people import FormatError
from blanketgen.annotate.report import SubjectStats
from blanketgen.annotate.segments import SegmentOutcome, SegmentsFile, SegmentSummary
from blanketgen.runner.tasks import (
    RenderResult,
    RenderTask,
    SegmentRef,
    SimResult,
    SimulateTask,
    as_dict,
    from_dict,
    from_wire,
    to_wire,
)
from blanketgen.simulate.segments import EndReason


def _frames() -> list[records.FrameRecord]:
    """Two frames, the second with two people, as a render task writes them."""
    rng = np.random.default_rng(1)
    out = []
    for f, people in ((3, 1), (4, 2)):
        image = {
            "file_name": f"v/image_{f:05d}.jpg",
            "sequence": "test/seq",
            "width": 64,
            "height": 48,
            "cam_param": {"focal": [50.0, 50.0], "princpt": [31.5, 23.5]},
            "source_sequence": "seq",
            "source_frame": f,
            "video": "v",
            "camera_interpolated": f == 4,
            "blanket_coverage": 0.25,
        }
        hyb, cc = [], []
        for q in range(people):
            vis = rng.integers(0, 3, 24)
            hyb.append(
                {
                    "id": -1,
                    "image_id": -1,
                    "bbox": [1.0, 2.0, 30.0, 40.0],
                    "person_id": q,
                    "smpl_param": {"shape": [0.0] * 10, "pose": [0.1] * 72, "trans": [0.0, 0.1, 3.0], "gender": "n"},
                    "h36m_joints": rng.normal(size=(17, 3)).tolist(),
                    "smpl_joint_cam": rng.normal(size=(24, 3)).tolist(),
                    "smpl_joint_img": rng.normal(size=(24, 3)).tolist(),
                    "smpl_joint_visibility": vis.tolist(),
                    "smpl_joint_hidden_by_blanket": (vis == 1).astype(int).tolist(),
                    "smpl_joint_hidden_by_body": [0] * 24,
                    "smpl_joint_in_image": (vis > 0).astype(int).tolist(),
                    "blanket_coverage": 0.25,
                }
            )
            mask = np.zeros((48, 64), bool)
            mask[10:20, 5 + q : 15] = True
            v = rng.integers(0, 3, 17)
            cc.append(
                coco.person_annotation(
                    rng.uniform(0, 40, (17, 2)),
                    v,
                    [1.0, 2.0, 30.0, 40.0],
                    100.0,
                    mask,
                    ~mask & (mask.sum() > 0),
                    v == 1,
                    np.zeros(17, bool),
                    0.25,
                    person_id=q,
                    video="v",
                    source_frame=f,
                )
            )
        out.append(records.FrameRecord(image, hyb, cc, 0.25))
    return out


def _run_docs() -> RunDocs:
    fell = EndReason.BLANKET_FELL_OFF
    segs = [
        SegmentSummary(
            "test",
            "seq",
            0,
            "seq_p0_f00000",
            0,
            5,
            43,
            "abc",
            SegmentOutcome(5, fell, 2, 1.5, {}, 1, (0,), {"0": fell}, 4),
            camera_interpolated=1,
            coverage={"mean": 0.3, "min": 0.2, "max": 0.4},
        ),
        SegmentSummary(
            "test",
            "seq",
            1,
            "seq_p1_f00000",
            0,
            0,
            48,
            "def",
            SegmentOutcome(0, fell, 0, 0.0, {}, 0, (1,), {"1": fell}, 0),
        ),
    ]
    stats = [SubjectStats("test", "seq", 0, 60, 4, 1), SubjectStats("test", "seq", 1, 60, 0, 0)]
    return RunDocs(SegmentsFile(segs, "/data/3DPW", {"seed": 0}, "0" * 64, 2), stats)


def _augmented_root(root):
    """The split's two jsons and an image per frame, as a run leaves them."""
    from PIL import Image

    for name in ("hybrik", "coco_keypoints"):
        FORMATS[name].write(FORMATS[name].file(root, "test"), FORMATS[name].build(_frames()))
    for im in FORMATS["coco_keypoints"].read(FORMATS["coco_keypoints"].file(root, "test")).images:
        (root / "imageFiles" / im["file_name"]).parent.mkdir(parents=True, exist_ok=True)
        Image.new("RGB", (im["width"], im["height"]), (im["id"] * 40, 90, 10)).save(
            root / "imageFiles" / im["file_name"]
        )
    return root


def _build_input(name, tmp_path):
    """What each stage builds its format from."""
    from blanketgen.annotate.coco_results import result_entry
    from blanketgen.annotate.shards import ShardSource

    fmt = FORMATS[name]
    if fmt.stage == "run":
        return _frames() if fmt.per_split else _run_docs()
    if name == "coco_results":
        return [
            result_entry(i, q, np.random.default_rng(i).uniform(0, 40, (17, 3))) for i, q in ((0, 0), (1, 0), (1, 1))
        ]
    assert name == "webdataset", f"{name}: add its build input here"
    return ShardSource(_augmented_root(tmp_path / "aug"), "test", shard_size=2)


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_every_registered_format_reads_back_what_it_wrote(tmp_path, name):
    fmt = FORMATS[name]
    doc = fmt.build(_build_input(name, tmp_path))
    path = fmt.file(tmp_path / "out", "test")
    fmt.write(path, doc)
    if name == "webdataset":  # a stream of samples: compare with a second build's
        written = fmt.read(path)
        assert written == list(fmt.build(_build_input(name, tmp_path)).samples) and len(written) == 3
        assert len(list(path.parent.glob("test-*.tar"))) == 2
        return
    assert fmt.read(path) == doc
    json.loads(path.read_text())  # plain json for every client


def test_chunk_records_read_back_what_was_written(tmp_path):
    frames = _frames()
    records.write_chunk(tmp_path / "chunk.json", frames)
    assert records.read_chunk(tmp_path / "chunk.json") == frames


def test_both_jsons_give_the_same_people_with_matching_ids(tmp_path):
    for name in ("hybrik", "coco_keypoints"):
        fmt = FORMATS[name]
        fmt.write(fmt.file(tmp_path, "test"), fmt.build(_frames()))
    kind3, people3 = read_people(FORMATS["hybrik"].file(tmp_path, "test"))
    kind2, people2 = read_people(FORMATS["coco_keypoints"].file(tmp_path, "test"))
    assert (kind3, kind2) == ("3d", "2d") and len(people3) == len(people2) == 3
    hyb = json.loads(FORMATS["hybrik"].file(tmp_path, "test").read_text())
    cc = json.loads(FORMATS["coco_keypoints"].file(tmp_path, "test").read_text())
    for a in cc["annotations"]:  # each COCO person names the HybrIK annotation of the same image and person
        h = hyb["annotations"][a["hybrik_annotation_id"]]
        assert (h["image_id"], h["person_id"]) == (a["image_id"], a["person_id"])
    assert [p.person_id for p in people3] == [0, 0, 1]
    assert np.array_equal(people3[2].visibility, _frames()[1].hybrik[1]["smpl_joint_visibility"])
    assert people2[1].keypoints_px.shape == (17, 2) and people2[0].file_name == "test/seq/v/image_00003.jpg"


def test_a_file_of_another_kind_is_refused_naming_it(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text(json.dumps({"images": []}))
    with pytest.raises(FormatError, match=r"x\.json.*'annotations'"):
        read_people(bad)
    with pytest.raises(FormatError, match=r"no run report"):
        FORMATS["report"].read(tmp_path / "report.json")


_OUTCOME = SegmentOutcome(
    30,
    EndReason.BLANKET_FELL_OFF,
    2,
    1.25,
    {"bed": {"inside": 3}},
    3,
    (0, 2),
    {"0": EndReason.BLANKET_FELL_OFF, "2": EndReason.ANOTHER_SUBJECT_ENDED},
    1,
)


def test_task_records_survive_the_wire_and_the_manifest():
    ref = SegmentRef("id1", "/out", "/root", "/root/a.pkl", "train", 1, 10, 40, 3)
    for rec in (
        SimulateTask(ref),
        RenderTask(ref, (0, 8), "/out/v.partial"),
        SimResult(_OUTCOME, {"simulate": 3.5}, 44, "host:1"),
        RenderResult(8, "work/id1/chunk_00000.json", {"render": 1.0}, "host:2"),
    ):
        assert from_wire(json.loads(json.dumps(to_wire(rec)))) == rec
        assert from_dict(type(rec), json.loads(json.dumps(as_dict(rec)))) == rec
    back = from_wire(json.loads(json.dumps(to_wire(SimResult(_OUTCOME, {}, 0, "")))))
    assert type(back.outcome.reason) is EndReason and type(back.outcome.reasons["2"]) is EndReason


def test_a_finished_segment_survives_the_manifest_with_its_outcome():
    seg = SegmentSummary(
        "train", "a", -1, "a_all_f00010", 10, 20, 28, "id2", _OUTCOME, chunks=("work/id2/chunk_00000.json",)
    )
    back = SegmentSummary.from_dict(json.loads(json.dumps(seg.as_dict())))
    assert back == seg and back.end == 30 and back.reason is EndReason.BLANKET_FELL_OFF and back.covered == (0, 2)


def test_a_ray_node_that_cannot_see_the_output_folder_is_named():
    from blanketgen.runner.executors import SharedFolderError, check_shared_folder

    check_shared_folder("/shared/out", {"10.0.0.1 (head)": True, "10.0.0.2 (gpu1)": True})
    with pytest.raises(
        SharedFolderError, match=r"node\(s\) 10\.0\.0\.2 \(gpu1\) cannot see the output folder /shared/out"
    ):
        check_shared_folder("/shared/out", {"10.0.0.1 (head)": True, "10.0.0.2 (gpu1)": False})


class StillCloth:
    """A cloth backend outside BlanketGen, named by its import path: the blanket at rest."""

    def simulate(self, job, on_frame=None):
        for i in range(job.frames):
            if not on_frame(i, np.stack([b.rest_vertices.astype(np.float32) for b in job.blankets])):
                break


class NoRender:
    def __init__(self, device="cpu"):
        self.device = device

    def render(self, job, frames):
        for _ in frames:
            yield np.zeros((job.intrinsics.height, job.intrinsics.width, 4), np.float32)


@pytest.mark.slow  # several seconds: worker processes or a whole run
def test_backends_named_by_import_path_run_in_worker_processes(tmp_path):
    """Spawned workers know nothing of the driver's registrations: a backend outside
    BlanketGen is named as package.module:Class and each worker imports it."""
    from blanketgen.config import BlanketGenConfig
    from blanketgen.runner.augment import Augmenter

    from conftest import write_fixture, write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    write_fixture(tmp_path / "pw3d", n_frames=4, size=(32, 48), subjects=2)
    cfg = BlanketGenConfig().with_overrides(
        **{
            "body_model": "smpl",
            "smpl_dir": str(tmp_path / "smpl"),
            "cloth.backend": "test_formats:StillCloth",
            "render.backend": "test_formats:NoRender",
            "qc.falloff_distance_m": 5.0,
            "schedule.chunk_frames": 2,
        }
    )
    result = Augmenter(cfg, workers=2).run(tmp_path / "pw3d", tmp_path / "out", ("train",))
    assert result.frames == 8 and {s.reason for s in result.segments} == {"end_of_valid_frames"}
    from blanketgen.config import ConfigError

    with pytest.raises(
        ConfigError,
        match=r"cloth\.backend 'nope' is not registered; allowed: blender, newton, or package\.module:Class",
    ):
        BlanketGenConfig().with_overrides(**{"cloth.backend": "nope"})
