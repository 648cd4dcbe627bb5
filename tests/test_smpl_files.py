"""The official SMPL files, read without chumpy, under their distributed names."""

import pickle

import numpy as np
import pytest

from blanketgen.body.smpl_file import SmplFileError, find_smpl_file, load_smpl_file
from blanketgen.body.smpl_model import SmplBody

from conftest import write_toy_smpl


def _pose(body):
    rng = np.random.default_rng(3)
    poses = rng.normal(0, 0.3, (4, 72))
    return body.pose(poses, np.r_[0.5, np.zeros(9)], rng.normal(0, 0.1, (4, 3)), "n")


def test_the_official_layout_poses_exactly_like_the_plain_file(tmp_path):
    write_toy_smpl(tmp_path / "plain")
    official = write_toy_smpl(tmp_path / "official", "basicModel_neutral_lbs_10_207_0_v1.0.0.pkl", official=True)
    raw = official.read_bytes()
    assert b"chumpy.ch\nCh" in raw and b"copy_reg\n_reconstructor" in raw and b"scipy.sparse.csc\ncsc_matrix" in raw
    with pytest.raises(ModuleNotFoundError, match="chumpy"):  # what smplx's own loader meets
        pickle.loads(raw, encoding="latin1")
    a, b = _pose(SmplBody(tmp_path / "plain")), _pose(SmplBody(tmp_path / "official"))
    assert np.allclose(a.vertices, b.vertices, atol=1e-6) and np.allclose(a.joints, b.joints, atol=1e-6)
    assert np.ptp(a.joints[:, 20], axis=0).max() > 0.05  # the wrist really moved: the poses were applied


def test_official_names_in_any_case_and_version_and_smplx_names(tmp_path):
    names = {
        "neutral": "basicmodel_neutral_lbs_10_207_0_v1.1.0.pkl",
        "male": "basicmodel_m_lbs_10_207_0_v1.0.0.pkl",
        "female": "basicModel_f_lbs_10_207_0_v1.0.0.pkl",
    }
    for name in names.values():
        (tmp_path / name).write_bytes(b"")
    for gender, name in names.items():
        assert find_smpl_file(tmp_path, gender).name == name
    other = tmp_path / "smplx_names"
    other.mkdir()
    (other / "smpl_FEMALE.npz").write_bytes(b"")
    assert find_smpl_file(other, "female").name == "smpl_FEMALE.npz"


def test_a_missing_file_is_one_line_naming_the_folder_and_the_names(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SmplFileError) as err:
        SmplBody(tmp_path / "empty")
    msg = str(err.value)
    assert "\n" not in msg and str(tmp_path / "empty") in msg
    assert "SMPL_NEUTRAL.pkl" in msg and "basicmodel_neutral_lbs_10_207_0_v*.pkl" in msg


def test_the_npz_form_loads_without_pickle(tmp_path):
    path = write_toy_smpl(tmp_path / "plain")
    with open(path, "rb") as fh:
        data = pickle.load(fh)
    npz = tmp_path / "npz"
    npz.mkdir()
    np.savez(npz / "SMPL_NEUTRAL.npz", **data)
    a, b = _pose(SmplBody(tmp_path / "plain")), _pose(SmplBody(npz))
    assert np.allclose(a.joints, b.joints, atol=1e-6)


def test_anything_but_arrays_in_a_model_file_is_refused(tmp_path):
    import os

    class Evil:
        def __reduce__(self):
            return os.system, ("echo pwned",)

    path = tmp_path / "SMPL_NEUTRAL.pkl"
    path.write_bytes(pickle.dumps({"v_template": Evil()}, protocol=2))
    with pytest.raises(SmplFileError, match=r"refused to load global '(posix|os)\.system'"):
        load_smpl_file(path)


def test_the_runner_poses_a_sequence_with_the_official_file_named_in_the_config(tmp_path):
    """What ``augment --body-model smpl --smpl-dir DIR`` builds (the config's smpl_dir)."""
    import json

    from blanketgen.config import BlanketGenConfig
    from blanketgen.runner.augment import Augmenter

    from conftest import write_fixture
    from test_runner import Blank, Recorder

    write_toy_smpl(tmp_path / "smpl", "basicModel_neutral_lbs_10_207_0_v1.0.0.pkl", official=True)
    write_fixture(tmp_path / "pw3d", n_frames=3, size=(48, 64))
    cfg = BlanketGenConfig().with_overrides(
        **{"body_model": "smpl", "smpl_dir": str(tmp_path / "smpl"), "qc.falloff_distance_m": 5.0}
    )
    sim = Recorder()
    Augmenter(cfg, simulator=sim, renderer=Blank()).run(tmp_path / "pw3d", tmp_path / "out", ("train",))
    body = sim.jobs[0].colliders[0]
    assert body.vertices.shape[1] == 6890 and len(body.faces) == 24 * 8  # the toy model's mesh, posed
    db = json.loads((tmp_path / "out" / "json" / "3DPW_train.json").read_text())
    assert len(db["annotations"]) == 3
