"""Bad input the review found passing or crashing: each is a one-line error naming the
file (and the sequence and subject), raised before any work."""

import pickle
import struct
import zlib

import numpy as np
import pytest

from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import DatasetError, read_sequence
from blanketgen.runner.augment import Augmenter

from conftest import write_fixture


def _png_claiming(width: int, height: int) -> bytes:
    """A PNG whose header claims width x height (a decompression bomb's header)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\x00" * 16)) + chunk(b"IEND", b"")
    )


@pytest.mark.parametrize("frame", [0, 2])
def test_an_image_claiming_a_huge_size_is_one_line_naming_the_file(tmp_path, frame):
    from blanketgen.runner.frames import load_frame

    pkl = write_fixture(tmp_path / "pw3d", n_frames=3, size=(32, 48))
    bomb = tmp_path / "pw3d" / "imageFiles" / "fixture_seq" / f"image_{frame:05d}.jpg"
    bomb.write_bytes(_png_claiming(100_000, 100_000))
    with pytest.raises(DatasetError) as err:
        seq = read_sequence(pkl)
        load_frame(seq, frame, (32, 48))
    msg = str(err.value)
    assert "\n" not in msg and str(bomb) in msg and "DecompressionBombError" in msg


def _with_joints(tmp_path, change):
    pkl = write_fixture(tmp_path / "pw3d", n_frames=3, size=(32, 48))
    data = pickle.loads(pkl.read_bytes(), encoding="latin1")
    j = data["jointPositions"][0].reshape(3, 24, 3)
    data["jointPositions"][0] = change(j).reshape(3, 72)
    pkl.write_bytes(pickle.dumps(data, protocol=2))
    return tmp_path / "pw3d"


def _scaled(s):
    return lambda j: j[:, :1] + s * (j - j[:, :1])


def _long_left_shin(j):
    j = j.copy()
    j[:, 7] = j[:, 4] + 1.6 * (j[:, 7] - j[:, 4])
    return j


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda j: np.repeat(j[:, :1], 24, axis=1), r"all 24 joints within 0 mm of one point"),
        (_scaled(0.1), r"a 0\.3\d m tall person"),
        (_scaled(1.9), r"a 3\.0\d m tall person"),
        (_long_left_shin, r"left and right shin of \d+ and \d+ mm"),
    ],
)
def test_joints_that_cannot_be_a_person_are_refused_naming_sequence_and_subject(tmp_path, change, message):
    root = _with_joints(tmp_path, change)
    cfg = BlanketGenConfig()
    with pytest.raises(
        DatasetError, match=r"sequence fixture_seq subject 0: its joints are not a plausible person \(" + message
    ):
        Augmenter(cfg, body=object()).run(root, tmp_path / "out", ("train",))  # refused before any body is built
