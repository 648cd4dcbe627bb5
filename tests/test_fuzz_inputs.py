"""Fuzzing the inputs: corrupted 3DPW pickles and frames end in a DatasetError naming the
file, never in a traceback from deep inside numpy, pickle or PIL."""

import io
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from blanketgen.datasets.pw3d import DatasetError, read_sequence
from blanketgen.runner.frames import load_frame

KEYS = [
    "poses",
    "trans",
    "betas",
    "cam_poses",
    "cam_intrinsics",
    "campose_valid",
    "genders",
    "jointPositions",
    "poses2d",
    "poses_60Hz",
    "trans_60Hz",
    "img_frame_ids",
    "sequence",
]
# Every value each field is replaced by ("drop": the field removed). The fixture has 2
# subjects, 6 frames and 60 Hz poses.
JUNK = {
    "drop": None,
    "none": None,
    "int": 7,
    "bigint": 10**12,
    "float": 1.5,
    "nan": float("nan"),
    "text": "ab",
    "empty_text": "",
    "bytes": b"\x00\x01",
    "floats": [1.0, float("nan")],
    "empty_list": [],
    "empty_dict": {},
    "wrong_shape": [np.zeros((3, 7))],
    "nan_rows": [np.full((6, 72), np.nan)],
    "object_array": [np.zeros((6, 72), dtype=object)],
    "rank3": np.zeros((2, 2, 2)),
    "ragged": [[1, 2], [3]],
    "with_none": [np.zeros((6, 72)), None],
    "strings": ["x"],
    "str_array": np.array(["a", "b"]),
    "inf": [np.inf * np.ones((6, 3))],
    "zero_frames": [np.zeros((0, 72))],
    "rank2": np.zeros((6, 2)),
    "short": [np.zeros((5, 72))] * 2,
    "one_subject_too_many": [np.zeros((6, 72))] * 3,
}
# The odd but valid: optional fields absent, and a sequence name that is a plain name.
ACCEPTED = {
    ("genders", "drop"),
    ("jointPositions", "drop"),
    ("jointPositions", "none"),
    ("poses2d", "drop"),
    ("poses2d", "none"),
    ("img_frame_ids", "drop"),
    ("img_frame_ids", "none"),
    ("sequence", "drop"),
    ("sequence", "text"),
}


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    from conftest import write_fixture

    root = tmp_path_factory.mktemp("fuzz") / "pw3d"
    write_fixture(root, n_frames=6, size=(32, 48), subjects=2, limb_flick=0.1)
    pkl = next((root / "sequenceFiles" / "train").glob("*.pkl"))
    return root, pkl, pickle.loads(pkl.read_bytes(), encoding="latin1")


def _expect_clean_error(path, root):
    with pytest.raises(DatasetError) as err:
        read_sequence(path, "train", root)
    assert str(path) in str(err.value) and "\n" not in str(err.value), str(err.value)


@pytest.mark.parametrize("key", KEYS)
@pytest.mark.parametrize("junk", list(JUNK))
def test_a_field_replaced_by_junk_is_refused_unless_listed_as_valid(clean, key, junk):
    root, _pkl, data = clean
    bad = dict(data)
    if junk == "drop":
        bad.pop(key, None)
    else:
        bad[key] = JUNK[junk]
    path = root / "sequenceFiles" / "train" / f"fuzzed_{key}_{junk}.pkl"
    path.write_bytes(pickle.dumps(bad, protocol=2))
    if (key, junk) in ACCEPTED:
        seq = read_sequence(path, "train", root)
        assert seq.num_subjects == 2 and seq.num_frames == 6
    else:
        _expect_clean_error(path, root)
    path.unlink()


@settings(
    max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=6))
def test_truncated_or_bit_flipped_pickles_are_clean_errors(clean, cut, flips):
    root, pkl, _ = clean
    raw = bytearray(pkl.read_bytes())
    raw = raw[: max(1, int(len(raw) * cut))] if cut < 1.0 else raw
    for pos, byte in flips:
        raw[min(len(raw) - 1, int(pos * len(raw)))] = byte
    path = root / "sequenceFiles" / "train" / "fuzzed_bytes.pkl"
    path.write_bytes(bytes(raw))
    try:
        seq = read_sequence(path, "train", root)
    except DatasetError as err:
        assert str(path) in str(err) and "\n" not in str(err), str(err)
    else:  # a flip inside an array's payload gives other numbers of the same shapes: still a valid file
        assert (seq.num_subjects, seq.num_frames) == (2, 6) and all(np.isfinite(sb.poses).all() for sb in seq.subjects)


def test_a_malicious_pickle_is_refused_without_running_it(clean, tmp_path):
    root, _, _ = clean

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"poses": Evil()}))
    with pytest.raises(DatasetError, match="evil.pkl"):
        read_sequence(path, "train", root)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.05, 1.0), st.integers(0, 255)), max_size=8))
def test_corrupted_frames_are_clean_errors(clean, tmp_path_factory, cut, flips):
    root, pkl, _ = clean
    seq = read_sequence(pkl, "train", root)
    buf = io.BytesIO()
    Image.new("RGB", (32, 48), (90, 120, 150)).save(buf, "JPEG")
    raw = bytearray(buf.getvalue())
    raw = raw[: int(len(raw) * cut)]
    for pos, byte in flips:
        if raw:
            raw[min(len(raw) - 1, int(pos * len(raw)))] = byte
    frame = seq.frames.paths[2]
    original = frame.read_bytes()
    try:
        frame.write_bytes(bytes(raw))
        try:
            out = load_frame(seq, 2, (32, 48))
            assert out.shape == (48, 32, 3)  # a flip the decoder tolerates: still a frame of the right size
        except DatasetError as err:
            assert "image_00002.jpg" in str(err) and "frame 2" in str(err)
    finally:
        frame.write_bytes(original)
