"""HybrIK's own annotations as the reference: copied per source frame and person (matched
by joints, not order), rescaled to the output size; frames it lacks keep ours, flagged."""

import json

import numpy as np
import pytest

from blanketgen.annotate.reference import ReferenceError, ReferenceFrame, match_people
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import read_sequence
from blanketgen.runner.augment import Augmenter

from conftest import opencv_project, write_fixture
from test_runner import Blank, Recorder


def _hybrik_reference(pkl, path, skip_frame):
    """A json laid out as HybrIK's 3DPW_test_new.json, computed here from the fixture: people
    listed in reverse order, one frame missing, values marked so a copy can be told apart."""
    seq = read_sequence(pkl)
    W, H = seq.image_size
    K = seq.cameras.K[0]
    images, anns = [], []
    for f in range(seq.num_frames):
        if f == skip_frame:
            continue
        images.append(
            {
                "id": len(images),
                "file_name": f"image_{f:05d}.jpg",
                "sequence": seq.name,
                "width": W,
                "height": H,
                "cam_param": {"focal": [K[0, 0] + 1.0, K[1, 1] + 1.0], "princpt": [K[0, 2], K[1, 2]]},
            }
        )
        for q in reversed(range(seq.num_subjects)):
            E = seq.cameras.extrinsics[f]
            cam = seq.subjects[q].joints_world[f] @ E[:3, :3].T + E[:3, 3]
            uv = opencv_project(seq.subjects[q].joints_world[f], K, E)
            anns.append(
                {
                    "id": len(anns),
                    "image_id": images[-1]["id"],
                    "bbox": [10.0, 20.0, 8.0, 16.0],
                    "smpl_param": {
                        "shape": [0.5] * 10,
                        "pose": [0.01 * q] * 72,
                        "trans": [9.0, 9.0, 9.0],
                        "gender": "m",
                    },
                    "h36m_joints": (np.ones((17, 3)) * (q + 1)).tolist(),
                    "smpl_joint_cam": cam.tolist(),
                    "smpl_joint_img": np.concatenate([uv, cam[:, 2:]], 1).tolist(),
                    "fitted_3d_pose": (cam + 0.001).tolist(),
                }
            )
    path.write_text(json.dumps({"images": images, "annotations": anns}))
    return seq


@pytest.mark.slow  # several seconds: worker processes or a whole run
def test_reference_annotations_are_copied_by_person_and_rescaled(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    body = SmplBody(tmp_path / "smpl")
    pkl = write_fixture(tmp_path / "pw3d", n_frames=4, size=(48, 64), subjects=2)
    (tmp_path / "ref").mkdir()
    seq = _hybrik_reference(pkl, tmp_path / "ref" / "3DPW_train_new.json", skip_frame=2)
    cfg = BlanketGenConfig().with_overrides(
        **{
            "body_model": "smpl",
            "smpl_dir": str(tmp_path / "smpl"),
            "output.size": (24, 32),
            "qc.falloff_distance_m": 5.0,
            "reference_json": str(tmp_path / "ref"),
        }
    )
    Augmenter(cfg, body=body, simulator=Recorder(), renderer=Blank()).run(
        tmp_path / "pw3d", tmp_path / "out", ("train",)
    )
    db = json.loads((tmp_path / "out" / "json" / "3DPW_train.json").read_text())
    ref = json.loads((tmp_path / "ref" / "3DPW_train_new.json").read_text())
    images = {im["id"]: im for im in db["images"]}
    checked = 0
    for a in db["annotations"]:
        im = images[a["image_id"]]
        f, q = im["source_frame"], a["person_id"]
        if f == 2:  # not in the reference: our own annotation, flagged
            assert a["reference"] is False and a["smpl_param"]["trans"] != [9.0, 9.0, 9.0]
            continue
        assert a["reference"] is True
        assert a["h36m_joints"] == (np.ones((17, 3)) * (q + 1)).tolist()  # the right person, whatever the order
        r = next(
            r
            for r in ref["annotations"]
            if r["h36m_joints"][0][0] == q + 1 and ref["images"][r["image_id"]]["file_name"] == f"image_{f:05d}.jpg"
        )
        assert a["smpl_param"] == r["smpl_param"] and a["fitted_3d_pose"] == r["fitted_3d_pose"]
        assert np.allclose(
            np.asarray(a["smpl_joint_img"])[:, :2], (np.asarray(r["smpl_joint_img"])[:, :2] + 0.5) * 0.5 - 0.5
        )
        assert np.allclose(np.asarray(a["smpl_joint_img"])[:, 2], np.asarray(r["smpl_joint_img"])[:, 2])
        assert a["bbox"] == [5.0, 10.0, 4.0, 8.0] and a["area"] == 32.0
        assert "smpl_joint_visibility" in a  # our label fields stay
        K = seq.cameras.K[0]
        assert im["cam_param"]["focal"] == [(K[0, 0] + 1.0) * 0.5, (K[1, 1] + 1.0) * 0.5]
        checked += 1
    assert checked >= 4
    assert db["info"]["approximated_fields"] == ["h36m_joints"]  # frame 2 has only ours (no HybrIK regressor given)


def test_without_a_reference_the_json_lists_what_it_approximates(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl
    from test_runner import _run

    write_toy_smpl(tmp_path / "smpl")
    _run(tmp_path, SmplBody(tmp_path / "smpl"), Recorder(), n_frames=2)
    db = json.loads((tmp_path / "out" / "json" / "3DPW_train.json").read_text())
    assert db["info"]["approximated_fields"] == ["h36m_joints"]
    assert all("reference" not in a for a in db["annotations"])


def test_a_reference_person_near_two_subjects_is_an_error():
    j = np.zeros((24, 3))
    ref = ReferenceFrame({}, [{"id": 7, "smpl_joint_cam": (j + [0.05, 0, 0]).tolist()}], "ref.json")
    with pytest.raises(
        ReferenceError, match=r"ref\.json: seq frame 3: reference annotation 7 is 50 mm from subject 0 and 50 mm"
    ):
        match_people(ref, {0: j, 1: j + [0.1, 0, 0]}, "seq frame 3")
    assert match_people(ref, {0: j, 1: j + [2.0, 0, 0]}, "seq frame 3") == {0: ref.annotations[0]}
    assert match_people(ref, {1: j + [2.0, 0, 0]}, "seq frame 3") == {}  # nobody near: not copied


def test_a_missing_reference_file_fails_before_any_work(tmp_path):
    pkl = write_fixture(tmp_path / "pw3d", n_frames=2, size=(32, 48))
    assert pkl.exists()
    (tmp_path / "ref").mkdir()
    cfg = BlanketGenConfig().with_overrides(reference_json=str(tmp_path / "ref"))
    sim = Recorder()
    with pytest.raises(
        ReferenceError, match=r"expected one json for split 'train' \(like 3DPW_train_new\.json\), found none"
    ):
        Augmenter(cfg, body=object(), simulator=sim, renderer=Blank()).run(
            tmp_path / "pw3d", tmp_path / "out", ("train",)
        )
    assert sim.jobs == []
