import os
import pickle

import numpy as np
import pytest

from blanketgen.datasets.pw3d import DatasetError, list_sequences, read_sequence
from blanketgen.datasets.safe_pickle import UnsafePickleError, safe_load


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned > /tmp/blanketgen_pwned",))


def test_malicious_pickle_is_refused_with_the_global_named(tmp_path):
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"poses": [_Evil()]}))
    with pytest.raises(UnsafePickleError, match=r"evil.pkl.*(posix|os)\.system"):
        safe_load(path)


def test_reader_refuses_a_pickle_with_a_class(tmp_path):
    root = tmp_path / "r"
    (root / "sequenceFiles" / "train").mkdir(parents=True)
    p = root / "sequenceFiles" / "train" / "x.pkl"
    p.write_bytes(pickle.dumps({"poses": [_Evil()]}))
    with pytest.raises(DatasetError, match="refused to load global"):
        read_sequence(p)


def test_fixture_roundtrip(fixture_root):
    (split, path), = list_sequences(fixture_root)
    seq = read_sequence(path, split, fixture_root)
    assert split == "train" and seq.num_frames == 6 and seq.num_subjects == 1
    assert seq.betas[0].shape == (10,)  # first 10 of 300
    assert seq.image_size == (64, 96)
    assert seq.joints_world[0].shape == (6, 24, 3)
    assert seq.fps == 30.0  # 3DPW's pickles do not record it


def test_a_recorded_frame_rate_travels_with_the_sequence(fixture_root):
    (_, path), = list_sequences(fixture_root)
    _rewrite(path, fps=np.int64(25))
    assert read_sequence(path).fps == 25.0


def _rewrite(path, **changes):
    with open(path, "rb") as fh:
        data = pickle.load(fh, encoding="latin1")
    data.update(changes)
    with open(path, "wb") as fh:
        pickle.dump(data, fh, protocol=2)


@pytest.mark.parametrize("change, message", [
    (lambda d: {"poses": [np.full((6, 72), np.nan)]}, r"'poses' \(subject 0\) holds NaN .* frame 0"),
    (lambda d: {"poses": [np.zeros((6, 70))]}, r"'poses' .* shape \(N, 72\)"),
    (lambda d: {"trans": [np.zeros((5, 3))]}, r"'trans' .* 5 frames, cam_poses has 6"),
    (lambda d: {"cam_intrinsics": np.zeros((3, 3))}, r"cam_intrinsics"),
    (lambda d: {"fps": "30"}, r"'fps' must be the video frame rate"),
    (lambda d: {"fps": 0.0}, r"'fps' must be the video frame rate in \[1, 1000\] Hz"),
])
def test_bad_fields_are_named(fixture_root, change, message):
    (_, path), = list_sequences(fixture_root)
    _rewrite(path, **change(None))
    with pytest.raises(DatasetError, match=message):
        read_sequence(path)


def test_truncated_pickle_gives_a_clear_error(fixture_root):
    (_, path), = list_sequences(fixture_root)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match="not a readable sequence pickle"):
        read_sequence(path)


def test_unknown_sequence_is_named(fixture_root):
    with pytest.raises(DatasetError, match="nope"):
        list_sequences(fixture_root, names={"nope"})


def test_a_python2_pickle_reads_through_the_real_reader(fixture_root):
    """The fixture is written as Python 2's cPickle writes 3DPW's files (tests/py2pickle.py)."""
    (_, path), = list_sequences(fixture_root)
    raw = path.read_bytes()
    assert raw[:2] == b"\x80\x02" and b"U\x08sequence" in raw  # protocol 2, keys as Python 2 str (SHORT_BINSTRING)
    assert b"_codecs" not in raw and b"cnumpy.core.multiarray\n_reconstruct" in raw
    seq = read_sequence(path)
    assert seq.name == "fixture_seq" and seq.genders == ["m"] and seq.poses[0].dtype == np.float64
    assert seq.poses2d[0].shape == (6, 3, 18) and (seq.poses2d[0][:, 2] == 0).any()  # detections with misses


def test_the_fixture_joints_are_smpl_forward_kinematics_of_its_poses(tmp_path, fixture_root):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    (_, path), = list_sequences(fixture_root)
    seq = read_sequence(path)
    write_toy_smpl(tmp_path / "smpl")  # its rest skeleton is the fixture's
    out = SmplBody(tmp_path / "smpl").pose(seq.poses[0], seq.betas[0], seq.trans[0], "m")
    assert np.abs(out.joints - seq.joints_world[0]).max() < 1e-5
