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
from blanketgen.runner.context import load_frame

# Derandomized: CI sees the same examples on every run; widen max_examples (or drop
# derandomize) locally to hunt for new cases.
KEYS = ["poses", "trans", "betas", "cam_poses", "cam_intrinsics", "campose_valid", "genders", "jointPositions",
        "poses2d", "poses_60Hz", "trans_60Hz", "img_frame_ids", "sequence"]

junk = st.one_of(
    st.none(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
    st.binary(max_size=8), st.lists(st.floats(allow_nan=True), max_size=4), st.just([]), st.just({}),
    st.just([np.zeros((3, 7))]), st.just([np.full((6, 72), np.nan)]), st.just([np.zeros((6, 72), dtype=object)]),
    st.just(np.zeros((2, 2, 2))), st.just([[1, 2], [3]]), st.just([np.zeros((6, 72)), None]), st.just(["x"]),
    st.just(np.array(["a", "b"])), st.just([np.inf * np.ones((6, 3))]), st.just([np.zeros((0, 72))]),
)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    from conftest import write_fixture

    root = tmp_path_factory.mktemp("fuzz") / "pw3d"
    write_fixture(root, n_frames=6, size=(32, 48), subjects=2, limb_flick=0.1)
    pkl = next((root / "sequenceFiles" / "train").glob("*.pkl"))
    return root, pkl, pickle.loads(pkl.read_bytes(), encoding="latin1")


def _expect_clean_error(path, root):
    try:
        read_sequence(path, "train", root)
    except DatasetError as err:
        msg = str(err)
        assert str(path) in msg and "\n" not in msg, msg
    # Reading may also succeed: a mutation can leave the file valid.


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(KEYS), value=junk, drop=st.booleans())
def test_a_field_replaced_by_junk_is_a_clean_error(clean, tmp_path_factory, key, value, drop):
    root, _pkl, data = clean
    bad = dict(data)
    if drop:
        bad.pop(key, None)
    else:
        bad[key] = value
    path = root / "sequenceFiles" / "train" / "fuzzed.pkl"
    path.write_bytes(pickle.dumps(bad, protocol=2))
    _expect_clean_error(path, root)


@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=6))
def test_truncated_or_bit_flipped_pickles_are_clean_errors(clean, cut, flips):
    root, pkl, _ = clean
    raw = bytearray(pkl.read_bytes())
    raw = raw[: max(1, int(len(raw) * cut))] if cut < 1.0 else raw
    for pos, byte in flips:
        raw[min(len(raw) - 1, int(pos * len(raw)))] = byte
    path = root / "sequenceFiles" / "train" / "fuzzed_bytes.pkl"
    path.write_bytes(bytes(raw))
    _expect_clean_error(path, root)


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
    frame = seq.image_dir / "image_00002.jpg"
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
