"""`blanketgen synth`: the Kinect's geometry, participants and plans, and a tiny run end to
end (knee bend under a full and a half-pulled blanket) read back through the labels."""

import json

import numpy as np
import pytest

from blanketgen.camera import project, world_to_camera
from blanketgen.cli import main
from blanketgen.datasets.pw3d import read_sequence
from blanketgen.study.protocol import plan, write_plan
from blanketgen.synth import kinect
from blanketgen.synth.blankets import PRESETS
from blanketgen.synth.recordings import balanced, from_plan, parse_movements
from blanketgen.synth.subjects import sample_participants, split_of


def test_the_kinect_cameras_have_the_published_fields_of_view_and_look_down_on_the_bed():
    for K, fov in ((kinect.color_intrinsics(), kinect.COLOR_FOV_DEG), (kinect.depth_intrinsics(), kinect.DEPTH_FOV_DEG)):
        # The image edges' rays, measured back through the intrinsics.
        h = 2 * np.degrees(np.arctan(K.width / 2 / K.fx))
        v = 2 * np.degrees(np.arctan(K.height / 2 / K.fy))
        assert (h, v) == pytest.approx(fov, abs=1e-9)
    m = kinect.mount(np.zeros(3))
    K = kinect.color_intrinsics((1920, 1080))
    head, feet = np.array([[0.0, 0.0, -0.9]]), np.array([[0.0, 0.0, 0.9]])
    uv_head, uv_feet = (project(world_to_camera(p, m.color), K)[0] for p in (head, feet))
    assert uv_head[0] < K.cx < uv_feet[0] and abs(uv_head[1] - K.cy) < 1  # the bed along the image, head on the left
    centre = project(world_to_camera(np.zeros((1, 3)), m.color), K)[0]
    assert centre == pytest.approx([K.cx, K.cy], abs=1e-6)
    forward_c, forward_d = m.color[2, :3], m.depth[2, :3]  # optical axes in world
    assert forward_c @ [0, -1, 0] == pytest.approx(1.0)
    assert np.degrees(np.arccos(forward_c @ forward_d)) == pytest.approx(kinect.DEPTH_TILT_DEG)


def test_participants_follow_the_documented_distribution_and_splits_never_share_a_person():
    people = sample_participants(2000, seed=1)
    male = np.mean([p.sex == "m" for p in people])
    assert male == pytest.approx(9 / 14, abs=0.03)
    men = [p.height_m for p in people if p.sex == "m"]
    assert np.mean(men) == pytest.approx(1.74, abs=0.01) and max(men) <= 1.74 + 2.5 * 0.07 + 1e-9
    bmi = [p.weight_kg / p.height_m**2 for p in people]
    assert 18 - 0.1 <= min(bmi) and max(bmi) <= 40 + 0.1
    tall = max(people, key=lambda p: p.height_m).skeleton()
    short = min(people, key=lambda p: p.height_m).skeleton()
    assert np.ptp(tall[:, 1]) > np.ptp(short[:, 1])  # the skeleton follows the height
    splits = [split_of(k, 20) for k in range(20)]
    assert splits.count("train") == 14 and splits.count("validation") == 3 and splits.count("test") == 3
    recs = balanced(5, [1, 2], ["full"], ["white_light"], (60, 60))
    assert len({r.participant.code for r in recs}) == 2  # two recordings, dealt to two people


def test_a_protocol_plan_is_generated_exactly_and_the_blankets_are_five(tmp_path):
    paths = write_plan(plan(2, seed=4), tmp_path / "plan")
    recs = from_plan(paths[0])
    rows = plan(2, seed=4)
    assert len(recs) == len(rows) == 54
    for r, row in zip(recs, rows, strict=True):
        assert (r.participant.code, r.movement, r.bip, r.bpm, r.lighting, r.hand) == \
            (row.participant, row.movement, row.bip, row.bpm, row.lighting, row.hand)
    assert len({p.color for p in PRESETS.values()}) == 5
    assert parse_movements("knee bend,8") == [2, 8]
    with pytest.raises(ValueError, match="--movements"):
        parse_movements("cartwheel")


@pytest.fixture(scope="module")
def tiny_synth(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    cfg = out / "cfg.yaml"
    cfg.write_text("cloth:\n  grid_quads: 24\nschedule:\n  settle_frames: 10\n")
    assert main(["synth", "--out", str(out), "--movements", "2", "--bip", "off,full,half", "--timings", "1", "--bpm", "120",
                 "--size", "192x108", "--backend", "fast", "--config", str(cfg), "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_the_twin_has_the_augmented_poses_frame_by_frame_and_the_metadata(tiny_synth):
    meta = json.loads((tiny_synth / "recordings.json").read_text())
    assert {m["bip"] for m in meta.values()} == {"off", "full", "half"}
    hyb = json.loads((tiny_synth / "augmented" / "json" / "3DPW_test.json").read_text())
    by_image = {im["id"]: im for im in hyb["images"]}
    checked = 0
    for a in hyb["annotations"]:
        im = by_image[a["image_id"]]
        seq = read_sequence(tiny_synth / "source" / "sequenceFiles" / "test" / f"{im['source_sequence']}.pkl")
        assert seq.extra["movement"] == 2 and seq.extra["bip"] in ("full", "half")
        assert np.allclose(a["smpl_param"]["pose"], seq.poses[0][im["source_frame"]], atol=1e-6)
        checked += 1
    assert checked >= 2
    assert not any("off" in im["source_sequence"] for im in hyb["images"])  # BIP off: the twin only
    assert (tiny_synth / "contact_sheet.png").exists()


@pytest.mark.slow
def test_a_half_blanket_covers_the_ankles_not_the_hips_and_a_full_one_all_but_the_head(tiny_synth):
    coco = json.loads((tiny_synth / "augmented" / "json" / "coco_keypoints_test.json").read_text())
    first: dict[str, dict] = {}
    for im in sorted(coco["images"], key=lambda im: im["source_frame"]):
        first.setdefault(im["source_sequence"], im)
    anns = {a["image_id"]: a for a in coco["annotations"]}
    hidden = {name.split("_")[2]: set(anns[im["id"]]["hidden_by_blanket"]) for name, im in first.items()}
    assert {"left_ankle", "right_ankle"} <= hidden["half"]
    assert not {"left_hip", "right_hip"} & hidden["half"]
    assert {"left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"} <= hidden["full"]
    assert not {"nose", "left_eye", "right_eye"} & hidden["full"]


def test_a_sequence_s_scene_fields_are_read_and_malformed_ones_refused(tmp_path):
    import pickle

    from blanketgen.datasets.pw3d import DatasetError, write_sequence

    from conftest import write_fixture

    path = write_fixture(tmp_path / "pw3d")
    data = pickle.loads(path.read_bytes(), encoding="latin1")
    data["blanketgen_scene"] = {"bip": "half", "cloth": {"mass_kg": 0.02}, "blanket_color": [0.1, 0.2, 0.3]}
    write_sequence(tmp_path / "pw3d", "train", data)
    assert read_sequence(path).extra == data["blanketgen_scene"]
    data["blanketgen_scene"] = {"bip": np.zeros(3)}  # not a plain value
    write_sequence(tmp_path / "pw3d", "train", data)
    with pytest.raises(DatasetError, match="blanketgen_scene"):
        read_sequence(path)
