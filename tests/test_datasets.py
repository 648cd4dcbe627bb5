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
    ((split, path),) = list_sequences(fixture_root)
    seq = read_sequence(path, split, fixture_root)
    assert split == "train" and seq.num_frames == 6 and seq.num_subjects == 1
    assert seq.subjects[0].betas.shape == (10,) and seq.subjects[0].model == "smpl"  # first 10 of 300
    assert seq.image_size == (64, 96)
    assert seq.subjects[0].joints_world.shape == (6, 24, 3)
    assert seq.fps == 30.0  # 3DPW's pickles do not record it


def test_a_recorded_frame_rate_travels_with_the_sequence(fixture_root):
    ((_, path),) = list_sequences(fixture_root)
    _rewrite(path, fps=np.int64(25))
    assert read_sequence(path).fps == 25.0


def _rewrite(path, **changes):
    with open(path, "rb") as fh:
        data = pickle.load(fh, encoding="latin1")
    data.update(changes)
    with open(path, "wb") as fh:
        pickle.dump(data, fh, protocol=2)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: {"poses": [np.full((6, 72), np.nan)]}, r"'poses' \(subject 0\) holds NaN .* frame 0"),
        (lambda d: {"poses": [np.zeros((6, 70))]}, r"'poses' .* shape \(N, 72\)"),
        (lambda d: {"trans": [np.zeros((5, 3))]}, r"'trans' .* 5 frames, cam_poses has 6"),
        (lambda d: {"cam_intrinsics": np.zeros((3, 3))}, r"cam_intrinsics"),
        (lambda d: {"fps": "30"}, r"'fps' must be the video frame rate"),
        (lambda d: {"fps": 0.0}, r"'fps' must be the video frame rate in \[1, 1000\] Hz"),
    ],
)
def test_bad_fields_are_named(fixture_root, change, message):
    ((_, path),) = list_sequences(fixture_root)
    _rewrite(path, **change(None))
    with pytest.raises(DatasetError, match=message):
        read_sequence(path)


def test_truncated_pickle_gives_a_clear_error(fixture_root):
    ((_, path),) = list_sequences(fixture_root)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match="not a readable sequence pickle"):
        read_sequence(path)


def test_unknown_sequence_is_named(fixture_root):
    with pytest.raises(DatasetError, match="nope"):
        list_sequences(fixture_root, names={"nope"})


def test_a_python2_pickle_reads_through_the_real_reader(fixture_root):
    """The fixture is written as Python 2's cPickle writes 3DPW's files (tests/py2pickle.py)."""
    ((_, path),) = list_sequences(fixture_root)
    raw = path.read_bytes()
    assert raw[:2] == b"\x80\x02" and b"U\x08sequence" in raw  # protocol 2, keys as Python 2 str (SHORT_BINSTRING)
    assert b"_codecs" not in raw and b"cnumpy.core.multiarray\n_reconstruct" in raw
    seq = read_sequence(path)
    sb = seq.subjects[0]
    assert seq.name == "fixture_seq" and sb.gender == "m" and sb.poses.dtype == np.float64
    assert sb.poses2d.shape == (6, 3, 18) and (sb.poses2d[:, 2] == 0).any()  # detections with misses


def test_the_fixture_joints_are_smpl_forward_kinematics_of_its_poses(tmp_path, fixture_root):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import write_toy_smpl

    ((_, path),) = list_sequences(fixture_root)
    seq = read_sequence(path)
    write_toy_smpl(tmp_path / "smpl")  # its rest skeleton is the fixture's
    sb = seq.subjects[0]
    out = SmplBody(tmp_path / "smpl").pose(sb.poses, sb.betas, sb.trans, "m")
    assert np.abs(out.joints - sb.joints_world).max() < 1e-5


def test_the_record_holds_the_file_s_cameras_frames_and_60hz_poses_as_written(tmp_path):
    from conftest import write_fixture

    path = write_fixture(tmp_path / "pw3d", limb_flick=0.3)
    data = safe_load(path)
    seq = read_sequence(path)
    cams = seq.cameras
    assert np.array_equal(cams.extrinsics, data["cam_poses"]) and cams.dist is None
    x = np.array([0.3, -0.2, 4.0])  # world -> camera, x_cam = R x + t, as the 4x4 matrix maps it
    assert np.allclose(cams.R[2] @ x + cams.t[2], (data["cam_poses"][2] @ np.append(x, 1.0))[:3])
    assert cams.K.shape == (6, 3, 3) and np.array_equal(cams.fixed_intrinsics(), data["cam_intrinsics"])
    assert seq.frames.paths == tuple(
        tmp_path / "pw3d" / "imageFiles" / "fixture_seq" / f"image_{i:05d}.jpg" for i in range(6)
    )
    sb = seq.subjects[0]
    assert (
        sb.poses_60hz.shape == (12, 72)
        and sb.trans_60hz.shape == (12, 3)
        and seq.frame_60hz.tolist() == [0, 2, 4, 6, 8, 10]
    )
    assert sb.valid.dtype == bool and sb.valid.all() and seq.scene is None


def test_a_zooming_camera_has_no_fixed_intrinsics():
    from blanketgen.datasets.sequence import Cameras

    K = np.repeat(np.eye(3)[None], 3, axis=0)
    K[2, 0, 0] = 2.0
    assert Cameras(K, np.repeat(np.eye(3)[None], 3, axis=0), np.zeros((3, 3))).fixed_intrinsics() is None


def test_camera_poses_that_are_not_rigid_transforms_are_refused(fixture_root):
    ((_, path),) = list_sequences(fixture_root)
    cams = safe_load(path)["cam_poses"].copy()
    cams[4, 3] = [0.0, 0.0, 1.0, 1.0]
    _rewrite(path, cam_poses=cams)
    with pytest.raises(
        DatasetError, match=r"fixture_seq.pkl: field 'cam_poses' must be rigid transforms .* at frame 4"
    ):
        read_sequence(path)
