"""`blanketgen export webdataset`: shards that webdataset and a PyTorch DataLoader read back,
one sample per annotated person, matching the jsons."""

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from blanketgen.cli import main

pytestmark = pytest.mark.slow


def test_shards_load_in_a_dataloader_one_sample_per_person(demo_out, tmp_path, capsys):
    import torch
    import webdataset as wds

    shards = tmp_path / "shards"
    assert (
        main(
            [
                "export",
                "webdataset",
                str(demo_out / "augmented"),
                "--out",
                str(shards),
                "--split",
                "test",
                "--shard-size",
                "2",
            ]
        )
        == 0
    )
    assert "test: 2 shards" in capsys.readouterr().out
    urls = sorted(str(p) for p in shards.glob("test-*.tar"))
    # The README's loading snippet:
    ds = (
        wds.WebDataset(urls, shardshuffle=False)
        .decode("torchrgb")
        .to_tuple("__key__", "jpg", "hybrik.json", "coco.json")
    )
    loader = torch.utils.data.DataLoader(ds, batch_size=None, num_workers=0)
    got = list(loader)

    coco = json.loads((demo_out / "augmented" / "json" / "coco_keypoints_test.json").read_text())
    hybrik = json.loads((demo_out / "augmented" / "json" / "3DPW_test.json").read_text())
    assert len(got) == len(coco["annotations"]) == 3
    keys = [k for k, *_ in got]
    assert len(set(keys)) == len(keys) and not any("." in k for k in keys)
    for _key, image, hyb, cc in got:
        assert isinstance(image, torch.Tensor) and image.shape == (3, cc["image"]["height"], cc["image"]["width"])
        assert cc["annotation"] in coco["annotations"] and cc["image"] in coco["images"]
        assert hyb["annotation"] == hybrik["annotations"][cc["annotation"]["hybrik_annotation_id"]]
        assert hyb["image"]["id"] == cc["image"]["id"] == hyb["annotation"]["image_id"]


def test_a_failed_export_leaves_the_earlier_shards_alone(demo_out, tmp_path, capsys):
    out = tmp_path / "aug"
    shutil.copytree(demo_out / "augmented", out)
    shards = tmp_path / "shards"
    assert main(["export", "webdataset", str(out), "--out", str(shards), "--split", "test"]) == 0
    before = {p.name: p.read_bytes() for p in shards.glob("*.tar")}
    victim = next((out / "imageFiles").rglob("*.jpg"))
    victim.unlink()
    assert main(["export", "webdataset", str(out), "--out", str(shards), "--split", "test"]) == 2
    assert victim.name in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in shards.glob("*.tar")} == before
    # A split without people writes nothing and keeps what is there.
    from blanketgen.annotate.shards import Shards, write

    assert write(shards / "test", Shards(iter([]), 2)) == 0
    assert {p.name: p.read_bytes() for p in shards.glob("*.tar")} == before
    assert sorted(p.name for p in shards.iterdir()) == sorted(before)  # no hidden folders left behind


def test_a_real_outputs_originals_are_its_source_frames(demo_out, tmp_path):
    import webdataset as wds

    aug = demo_out / "augmented"
    shards = tmp_path / "mix"
    assert main(["export", "webdataset", str(aug), "--out", str(shards), "--split", "test", "--mix-original", "1"]) == 0
    root = json.loads((aug / "segments.json").read_text())["pw3d_root"]
    got = list(wds.WebDataset(sorted(str(p) for p in shards.glob("test-*.tar")), shardshuffle=False).decode())
    originals = [s for s in got if s["meta.json"]["kind"] == "original"]
    assert len(originals) == len(got) // 2 == 3
    for s in originals:
        im = s["coco.json"]["image"]
        source = Path(root) / "imageFiles" / im["source_sequence"] / f"image_{im['source_frame']:05d}.jpg"
        size = (im["width"], im["height"])
        with Image.open(source) as frame:
            if frame.size == size:
                assert s["jpg"] == source.read_bytes()
                continue
            expected = np.asarray(frame.convert("RGB").resize(size, Image.Resampling.LANCZOS), dtype=float)
        written = np.asarray(Image.open(io.BytesIO(s["jpg"])).convert("RGB"), dtype=float)
        assert written.shape == expected.shape and np.abs(written - expected).mean() < 3  # JPEG's loss only
