"""`blanketgen export webdataset --mix-original R --clip-length T`: originals interleaved at an
exact ratio with their blanket-free labels, and clips of consecutive frames of one person,
read back through webdataset. The output folder is written by hand here, so every expected
value is known."""

import io
import json

import numpy as np
import pytest
from PIL import Image
from pycocotools import mask as mask_utils

from blanketgen.cli import main

W, H = 8, 6
COCO17 = ["nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder"]
COCO17 += ["left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip"]
COCO17 += ["left_knee", "right_knee", "left_ankle", "right_ankle"]
# video -> (source sequence, {person: source frames written})
VIDEOS = {
    "walk_p0_f00000": ("walk", {0: [0, 1, 2, 3, 4, 5, 6], 1: [0, 1, 2, 3, 4]}),
    "walk_p0_f00007": ("walk", {0: [7, 8, 10, 11, 12]}),  # 9 not written: a gap
}
N = 17  # annotated people
VISIBLE_MASK = np.zeros((H, W), np.uint8)
VISIBLE_MASK[0:3, 2:6] = 1
BLANKET_MASK = np.zeros((H, W), np.uint8)
BLANKET_MASK[3:6, 2:6] = 1


def _jpg(path, color, size=(W, H)):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", size, color).save(path, quality=95)


def _rle(m):
    r = mask_utils.encode(np.asfortranarray(m))
    return {"size": [H, W], "counts": r["counts"].decode()}


def _coco_annotation(n, image_id, video, person, frame):
    kp = []
    for name in COCO17:
        v = {"left_knee": 1, "right_knee": 1, "left_ankle": 1, "right_wrist": 0}.get(name, 2)
        kp += [0, 0, 0] if v == 0 else [3.0, 4.0, v]
    return {
        "id": n,
        "image_id": image_id,
        "category_id": 1,
        "keypoints": kp,
        "num_keypoints": 16,
        "bbox": [1, 1, 5, 4],
        "area": int(VISIBLE_MASK.sum()),
        "segmentation": _rle(VISIBLE_MASK),
        "blanket_segmentation": _rle(BLANKET_MASK),
        "blanket_coverage": 0.5,
        "hidden_by_blanket": ["left_knee", "right_knee", "left_ankle"],
        "hidden_by_body": ["left_ankle"],
        "person_id": person,
        "video": video,
        "source_frame": frame,
        "hybrik_annotation_id": n,
    }


def _hybrik_annotation(n, image_id, person):
    vis, blanket, body = [2] * 24, [0] * 24, [0] * 24
    vis[4], blanket[4] = 1, 1  # left knee: the blanket alone
    vis[7], blanket[7], body[7] = 1, 1, 1  # left ankle: the blanket and a body
    vis[21] = 0  # right wrist: outside the image
    return {
        "id": n,
        "image_id": image_id,
        "person_id": person,
        "smpl_joint_visibility": vis,
        "smpl_joint_hidden_by_blanket": blanket,
        "smpl_joint_hidden_by_body": body,
        "blanket_coverage": 0.5,
    }


def _aug_color(video, frame):
    return (40 + 10 * frame, 0 if video.endswith("0000") else 120, 0)


def _orig_color(frame):
    return (0, 0, 40 + 10 * frame)


@pytest.fixture
def made(tmp_path):
    """(augmented root, 3DPW-like root): 17 annotated people in two videos of one sequence;
    the originals are twice the augmented frames' size."""
    out, src = tmp_path / "aug", tmp_path / "pw3d"
    cc = {"images": [], "annotations": [], "categories": []}
    hy = {"images": [], "annotations": [], "categories": []}
    frames: dict[tuple[str, int], int] = {}
    for video, (seq, people) in VIDEOS.items():
        for person, fs in people.items():
            for f in fs:
                if (video, f) not in frames:
                    image_id = frames[(video, f)] = len(frames)
                    name = f"{video}/image_{f:05d}.jpg"
                    _jpg(out / "imageFiles" / "train" / seq / name, _aug_color(video, f))
                    _jpg(src / "imageFiles" / seq / f"image_{f:05d}.jpg", _orig_color(f), (2 * W, 2 * H))
                    common = {"id": image_id, "width": W, "height": H, "source_sequence": seq, "source_frame": f}
                    cc["images"].append({**common, "file_name": f"train/{seq}/{name}", "video": video})
                    hy["images"].append({**common, "file_name": name, "sequence": f"train/{seq}", "video": video})
                n = len(cc["annotations"])
                cc["annotations"].append(_coco_annotation(n, frames[(video, f)], video, person, f))
                hy["annotations"].append(_hybrik_annotation(n, frames[(video, f)], person))
    assert len(cc["annotations"]) == N
    (out / "json").mkdir(parents=True)
    (out / "json" / "coco_keypoints_train.json").write_text(json.dumps(cc))
    (out / "json" / "3DPW_train.json").write_text(json.dumps(hy))
    seg = {"segments": [], "pw3d_root": str(src), "config": {"output": {"jpeg_quality": 95}}, "config_hash": ""}
    (out / "segments.json").write_text(json.dumps(seg))
    return out, src


def _export(out, shards, *args):
    return main(["export", "webdataset", str(out), "--out", str(shards), "--split", "train", *args])


def _load(shards, decode=()):
    import webdataset as wds

    urls = sorted(str(p) for p in shards.glob("train-*.tar"))
    return list(wds.WebDataset(urls, shardshuffle=False).decode(*decode))


def _rgb(data):
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def test_originals_are_mixed_in_at_exactly_the_ratio_and_spread_evenly(made, tmp_path):
    out, _src = made
    for ratio, expected in (("0", 0), ("0.25", 4), ("0.5", 9), ("1", 17)):  # round(R x 17), halves up
        shards = tmp_path / f"s{ratio}"
        assert _export(out, shards, "--mix-original", ratio, "--shard-size", "5") == 0
        got = _load(shards)
        kinds = [s["meta.json"]["kind"] for s in got]
        assert kinds.count("augmented") == N and kinds.count("original") == expected
        # Before each augmented sample (and at the end) the originals so far are
        # floor(expected / N x the augmented ones so far).
        aug = orig = 0
        for k in kinds:
            if k == "augmented":
                assert orig == expected * aug // N
            aug, orig = aug + (k == "augmented"), orig + (k == "original")
        assert orig == expected * aug // N
        keys = [s["__key__"] for s in got]
        assert len(set(keys)) == len(keys)
        augmented = {s["__key__"] for s in got if s["meta.json"]["kind"] == "augmented"}
        assert all(
            s["__key__"].removesuffix("_original") in augmented for s in got if s["meta.json"]["kind"] == "original"
        )


def test_the_seed_picks_the_originals_and_repeats_exactly(made, tmp_path):
    out, _src = made
    runs = {}
    for name, seed in (("a", "0"), ("b", "0"), ("c", "1")):
        assert _export(out, tmp_path / name, "--mix-original", "0.25", "--seed", seed) == 0
        runs[name] = [s["__key__"] for s in _load(tmp_path / name)]
    assert runs["a"] == runs["b"]
    assert runs["a"] != runs["c"]


def test_an_original_has_the_blanket_free_frame_and_the_blanket_hidden_joints_visible(made, tmp_path):
    out, _src = made
    shards = tmp_path / "s"
    assert _export(out, shards, "--mix-original", "1") == 0
    got = _load(shards)
    by_key = {s["__key__"]: s for s in got}
    for s in got:
        meta, cc, hyb = s["meta.json"], s["coco.json"], s["hybrik.json"]
        (frame,) = meta["source_frames"]
        pixels = _rgb(s["jpg"])
        assert pixels.shape == (H, W, 3)  # the original resized to the augmented frame's size
        if meta["kind"] == "augmented":
            assert np.abs(pixels - _aug_color(meta["video"], frame)).max() <= 3
            assert cc["annotation"]["keypoints"][3 * COCO17.index("left_knee") + 2] == 1
            continue
        assert np.abs(pixels - _orig_color(frame)).max() <= 3
        twin = by_key[s["__key__"].removesuffix("_original")]
        assert twin["meta.json"]["kind"] == "augmented" and twin["coco.json"]["image"] == cc["image"]
        v = {name: cc["annotation"]["keypoints"][3 * j + 2] for j, name in enumerate(COCO17)}
        assert v["left_knee"] == v["right_knee"] == 2  # hidden by the blanket only: visible
        assert v["left_ankle"] == 1  # also hidden by a body: stays hidden
        assert v["right_wrist"] == 0  # outside the image: stays out
        assert all(v[name] == 2 for name in COCO17 if name not in ("left_ankle", "right_wrist"))
        assert cc["annotation"]["keypoints"][0::3] == twin["coco.json"]["annotation"]["keypoints"][0::3]
        assert cc["annotation"]["hidden_by_blanket"] == [] and cc["annotation"]["hidden_by_body"] == ["left_ankle"]
        assert cc["annotation"]["blanket_coverage"] == 0.0
        seg = {**cc["annotation"]["segmentation"], "counts": cc["annotation"]["segmentation"]["counts"].encode()}
        assert (mask_utils.decode(seg) == (VISIBLE_MASK | BLANKET_MASK)).all()
        assert cc["annotation"]["area"] == int((VISIBLE_MASK | BLANKET_MASK).sum())
        vis = hyb["annotation"]["smpl_joint_visibility"]
        assert vis[4] == 2 and vis[7] == 1 and vis[21] == 0
        assert all(x == 2 for j, x in enumerate(vis) if j not in (7, 21))
        assert hyb["annotation"]["smpl_joint_hidden_by_blanket"] == [0] * 24
        assert (
            hyb["annotation"]["smpl_joint_hidden_by_body"]
            == twin["hybrik.json"]["annotation"]["smpl_joint_hidden_by_body"]
        )


def test_the_originals_root_can_be_given_and_a_missing_frame_is_named(made, tmp_path, capsys):
    out, src = made
    moved = tmp_path / "elsewhere"
    src.rename(moved)
    assert _export(out, tmp_path / "s", "--mix-original", "1") == 2
    assert "--originals" in capsys.readouterr().err
    assert _export(out, tmp_path / "s", "--mix-original", "1", "--originals", str(moved)) == 0
    (moved / "imageFiles" / "walk" / "image_00003.jpg").unlink()
    assert _export(out, tmp_path / "s2", "--mix-original", "1", "--originals", str(moved)) == 2
    assert "image_00003.jpg" in capsys.readouterr().err
    assert not (tmp_path / "s2").exists() or not list((tmp_path / "s2").glob("*.tar"))
    (moved / "imageFiles" / "walk" / "image_00003.jpg").write_bytes(b"not a jpeg")
    assert _export(out, tmp_path / "s2", "--mix-original", "1", "--originals", str(moved)) == 2
    assert "image_00003.jpg: cannot decode" in capsys.readouterr().err


def test_clips_are_consecutive_frames_of_one_person_and_never_cross_videos(made, tmp_path):
    out, _src = made
    shards = tmp_path / "s"
    assert _export(out, shards, "--clip-length", "3") == 0
    got = _load(shards, ("rgb8",))
    tracks = sorted(
        (s["meta.json"]["video"], s["meta.json"]["person_id"], s["meta.json"]["source_frames"]) for s in got
    )
    # 0-6 -> 0-2, 3-5 (6 dropped); 0-4 -> 0-2 (3, 4 dropped); 7, 8 | 10-12 -> 10-12 (7, 8 dropped).
    assert tracks == [
        ("walk_p0_f00000", 0, [0, 1, 2]),
        ("walk_p0_f00000", 0, [3, 4, 5]),
        ("walk_p0_f00000", 1, [0, 1, 2]),
        ("walk_p0_f00007", 0, [10, 11, 12]),
    ]
    for s in got:
        meta = s["meta.json"]
        assert meta["kind"] == "augmented" and s["__key__"].endswith("_t3")
        assert sorted(k for k in s if k.endswith(".jpg")) == ["000.jpg", "001.jpg", "002.jpg"]
        for t, f in enumerate(meta["source_frames"]):
            img = s[f"{t:03d}.jpg"]
            assert img.shape == (H, W, 3) and np.abs(img.astype(int) - _aug_color(meta["video"], f)).max() <= 3
            cc, hyb = s["coco.json"][t], s["hybrik.json"][t]
            assert cc["image"]["video"] == meta["video"] and cc["image"]["source_frame"] == f
            assert cc["annotation"]["person_id"] == hyb["annotation"]["person_id"] == meta["person_id"]
            assert hyb["image"]["id"] == cc["image"]["id"]


def test_a_mix_of_clips_adds_whole_clips_of_originals(made, tmp_path):
    out, _src = made
    shards = tmp_path / "s"
    assert _export(out, shards, "--clip-length", "3", "--mix-original", "0.5") == 0  # 4 clips -> 2 originals
    got = _load(shards)
    kinds = [s["meta.json"]["kind"] for s in got]
    assert kinds.count("augmented") == 4 and kinds.count("original") == 2
    for s in got:
        meta = s["meta.json"]
        for t, f in enumerate(meta["source_frames"]):
            expected = _orig_color(f) if meta["kind"] == "original" else _aug_color(meta["video"], f)
            assert np.abs(_rgb(s[f"{t:03d}.jpg"]) - expected).max() <= 3
            left_knee = s["coco.json"][t]["annotation"]["keypoints"][3 * COCO17.index("left_knee") + 2]
            assert left_knee == (2 if meta["kind"] == "original" else 1)


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--mix-original", "1.5"], "--mix-original must be in [0, 1]"),
        (["--mix-original", "-0.1"], "--mix-original must be in [0, 1]"),
        (["--clip-length", "0"], "--clip-length must be in [1, 999]"),
    ],
)
def test_an_out_of_range_value_is_a_one_line_usage_error(made, tmp_path, capsys, args, option):
    out, _src = made
    assert _export(out, tmp_path / "s", *args) == 2
    err = capsys.readouterr().err
    assert option in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s").exists()
