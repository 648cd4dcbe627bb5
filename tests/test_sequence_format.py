"""BlanketGen's sequence file: 3DPW converted into it augments to the same output, a written
file reads back as the same record, and a bad field is one line naming the file and the field."""

import io
import json
import zipfile

import numpy as np
import pytest

from blanketgen.cli import main
from blanketgen.datasets.pw3d import DatasetError, list_sequences, read_sequence
from blanketgen.datasets.sequence_file import list_sequence_files, read_sequence_file, write_sequence_file

from conftest import snapshot, toy_smpl_config, write_fixture, write_toy_smpl


class Rest:
    """A simulator that leaves the blanket where it starts."""

    def simulate(self, job, on_frame=None):
        out = []
        for i in range(job.frames):
            v = job.blankets[0].rest_vertices.astype(np.float32)[None].copy()
            if on_frame is not None and not on_frame(i, v):
                break
            out.append(v)
        return np.stack(out)


class Splat:
    """A renderer that paints every blanket vertex's pixel in the blanket's colour: the frames
    depend on the camera and the blanket's placement."""

    def render(self, job, frames):
        K = job.intrinsics
        for fr in frames:
            img = np.zeros((K.height, K.width, 4), np.float32)
            for look, verts in zip(job.blankets, fr.blankets, strict=True):
                X = verts @ fr.extrinsic[:3, :3].T + fr.extrinsic[:3, 3]
                X = X[X[:, 2] > 0.01]
                u = np.round(K.fx * X[:, 0] / X[:, 2] + K.cx).astype(int)
                v = np.round(K.fy * X[:, 1] / X[:, 2] + K.cy).astype(int)
                ok = (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)
                img[v[ok], u[ok]] = [*look.color, 1.0]
            yield img


def _record_fields(seq):
    """Every field of the record, as plain values for comparison."""
    out = {k: getattr(seq, k) for k in ("name", "split", "fps", "image_size", "scene")}
    out["frames"] = [str(p) for p in seq.frames.paths]
    out["frame_60hz"] = seq.frame_60hz
    out["cameras"] = [seq.cameras.K, seq.cameras.R, seq.cameras.t, seq.cameras.dist]
    out["subjects"] = [vars(s) for s in seq.subjects]
    return out


def _assert_same(a, b, where="record"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert np.asarray(a).dtype == np.asarray(b).dtype and np.array_equal(a, b), where
    else:
        assert a == b, where


def test_a_written_file_reads_back_as_the_same_record(tmp_path):
    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=4, subjects=2, limb_flick=0.3)
    ((split, pkl),) = list_sequences(root)
    seq = read_sequence(pkl, split, root)
    path = write_sequence_file(seq, tmp_path / "seqs" / "fixture_seq.npz")
    back = read_sequence_file(path)
    assert back.path == path and back.subjects[1].poses_60hz.shape == (8, 72)
    _assert_same(_record_fields(seq), _record_fields(back))
    # The header is plain json in the zip, and the frames are referenced relative to the file.
    header = json.loads(zipfile.ZipFile(path).read("header.json"))
    assert header["frames"] == {"images": "../pw3d/imageFiles/fixture_seq/image_{frame:05d}.jpg", "first": 0}
    assert (header["format"], header["version"]) == ("blanketgen-sequence", 1)


def _augment(cfg, smpl_body, root, out, items=None):
    from blanketgen.runner.augment import Augmenter

    return Augmenter(cfg, body=smpl_body, simulator=Rest(), renderer=Splat()).run(root, out, ("train",), None, items)


@pytest.mark.slow  # two augmentations
def test_augmenting_the_converted_file_gives_the_3dpw_root_s_output(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    write_toy_smpl(tmp_path / "smpl")
    smpl_body = SmplBody(tmp_path / "smpl")
    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=3, size=(48, 64), limb_flick=0.2)
    assert main(["convert", "pw3d", "--pw3d-root", str(root), "--out", str(tmp_path / "seqs")]) == 0
    cfg = toy_smpl_config(tmp_path / "smpl")
    a = _augment(cfg, smpl_body, root, tmp_path / "from_pw3d")
    items = list_sequence_files([tmp_path / "seqs"])
    b = _augment(cfg, smpl_body, tmp_path / "seqs", tmp_path / "from_file", items)
    assert a.frames > 0 and a.frames == b.frames
    x, y = snapshot(tmp_path / "from_pw3d"), snapshot(tmp_path / "from_file")
    # Task ids fingerprint the input file (a pickle here, an npz there): all else is the same.
    for snap in (x, y):
        for s in snap["segments"]["segments"]:
            assert s.pop("task_id")
    assert x == y
    assert any(h for h in x["files"]) and len(x["files"]) == a.frames


def _rewrite(path, key, value):
    """The file with one member replaced (written with zipfile and numpy, not the writer)."""
    members = {n: zipfile.ZipFile(path).read(n) for n in zipfile.ZipFile(path).namelist()}
    if key == "header.json":
        members[key] = json.dumps({**json.loads(members[key]), **value}).encode()
    else:
        buf = io.BytesIO()
        np.save(buf, value)
        members[key + ".npy"] = buf.getvalue()
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("subjects/0/poses", "nan_at_2", r"field 'subjects/0/poses' holds NaN or infinite values at frame 2"),
        ("subjects/0/trans", np.zeros((3, 3)), r"field 'subjects/0/trans' has 3 frames, camera/R has 4"),
        ("subjects/0/valid", np.ones(4, np.float32), r"field 'subjects/0/valid' must be 4 booleans"),
        ("camera/K", np.tile(np.diag([-80.0, 80.0, 1.0]), (4, 1, 1)), r"field 'camera/K' must have positive focal"),
        ("camera/R", np.tile(2 * np.eye(3), (4, 1, 1)), r"field 'camera/R' must be a rotation .* at frame 0"),
        ("header.json", {"version": 2}, r"field 'version' is 2; this BlanketGen reads 1"),
        ("header.json", {"fps": "30"}, r"field 'fps' must be the video frame rate"),
        ("header.json", {"frames": {"images": "img_%05d.jpg"}}, r"field 'frames' must name images as a pattern"),
        ("header.json", {"subjects": [{"model": "mano", "gender": "m"}]}, r"field 'subjects/0/model' must be one of"),
    ],
)
def test_a_bad_field_is_one_line_naming_the_file_and_the_field(tmp_path, key, value, message):
    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=4)
    ((split, pkl),) = list_sequences(root)
    path = write_sequence_file(read_sequence(pkl, split, root), tmp_path / "bad.npz")
    if isinstance(value, str):
        poses = np.load(path)["subjects/0/poses"]
        poses[2, 5] = np.nan
        value = poses
    _rewrite(path, key, value)
    with pytest.raises(DatasetError, match=message) as err:
        read_sequence_file(path)
    assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)


def test_augment_refuses_mixed_inputs_with_one_line(tmp_path, capsys):
    rc = main(["augment", "--dataset", "sequence", "--pw3d-root", str(tmp_path), "--out", str(tmp_path / "o")])
    assert rc != 0
    assert "--dataset sequence reads either --sequences-dir DIR or --input FILE" in capsys.readouterr().err
