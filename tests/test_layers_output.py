"""output.layers and ``blanketgen composite``: the blanket layers a run writes rebuild its
frames byte for byte (stand-in simulator and renderer: no engine needed)."""

import os
import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from PIL import Image

from blanketgen.cli import main
from blanketgen.runner.augment import Augmenter

SRC = Path(__file__).resolve().parents[1] / "src"  # the code under test, in the child process too


class Resting:
    """A simulator that keeps the blanket at rest."""

    def simulate(self, job, on_frame=None):
        out = []
        for i in range(job.frames):
            v = job.blankets[0].rest_vertices.astype(np.float32)[None]
            if on_frame is not None and not on_frame(i, v):
                break
            out.append(v)
        return np.stack(out)


class Band:
    """A renderer that draws the blanket's colour in a band whose alpha ramps from 0 to 1
    across it, so the layer has transparent, partly and fully covered pixels."""

    colours: ClassVar[list] = []  # the colour of every frame drawn

    def render(self, job, frames):
        K = job.intrinsics
        colour = job.blankets[0].color
        for _ in frames:
            rgba = np.zeros((K.height, K.width, 4), np.float32)
            top, bottom = K.height // 3, K.height - 2
            rgba[top:bottom, :, :3] = colour
            rgba[top:bottom, :, 3] = np.linspace(0.0, 1.0, K.width, dtype=np.float32)
            self.colours.append(colour)
            yield rgba


def _augment(tmp_path, layers: bool, out: str = "out"):
    """A tiny run, its frames resized (output.size) and written at a JPEG quality of 80."""
    from blanketgen.body.smpl_model import SmplBody

    from conftest import toy_smpl_config, write_fixture, write_toy_smpl

    root = tmp_path / "pw3d"
    if not root.exists():
        write_toy_smpl(tmp_path / "smpl")
        write_fixture(root, n_frames=4, size=(48, 64))
    cfg = toy_smpl_config(
        tmp_path / "smpl",
        **{
            "qc.min_blanket_coverage": 0.0,
            "output.size": (40, 56),
            "output.jpeg_quality": 80,
            "output.layers": layers,
        },
    )
    body = SmplBody(tmp_path / "smpl")
    Band.colours.clear()
    Augmenter(cfg, body=body, simulator=Resting(), renderer=Band()).run(root, tmp_path / out, ("train",))
    return root, tmp_path / out


@pytest.fixture
def run(tmp_path):
    return _augment(tmp_path, layers=True)


def _frames(folder: Path) -> dict[Path, bytes]:
    return {p.relative_to(folder): p.read_bytes() for p in sorted((folder / "imageFiles").rglob("*.jpg"))}


def test_composite_through_the_cli_rebuilds_every_frame_byte_for_byte(run, tmp_path):
    root, out = run
    written = _frames(out)
    assert len(written) >= 3
    dest = tmp_path / "rebuilt"
    cmd = [sys.executable, "-m", "blanketgen.cli", "composite", str(out), "--originals", str(root), "--out", str(dest)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr + done.stdout
    assert _frames(dest) == written


def test_a_layer_is_straight_alpha_rgba_transparent_off_the_blanket(run):
    _, out = run
    layers = sorted((out / "layers").rglob("*.png"))
    frames = sorted((out / "imageFiles").rglob("*.jpg"))
    assert [p.relative_to(out / "layers").with_suffix("") for p in layers] == [
        p.relative_to(out / "imageFiles").with_suffix("") for p in frames
    ]
    with Image.open(layers[0]) as im:
        assert im.mode == "RGBA" and im.size == (40, 56)  # at output.size
        layer = np.asarray(im)
    alpha = layer[..., 3]
    assert (alpha[: 56 // 3] == 0).all() and (layer[: 56 // 3, :, :3] == 0).all()  # above the band: nothing
    partial = (alpha > 0) & (alpha < 255)
    assert partial.sum() > 10 and (alpha == 255).any()
    # Straight: a half-covered pixel keeps the blanket's full colour, not colour times alpha.
    expected = np.rint(np.array(Band.colours[0]) * 255).astype(np.uint8)
    assert (layer[alpha > 0][:, :3] == expected).all()


def test_a_missing_original_is_one_line_naming_it_and_nothing_written_is_deleted(run, tmp_path, capsys):
    root, out = run
    dest = tmp_path / "rebuilt"
    keep = dest / "imageFiles" / "mine.txt"
    keep.parent.mkdir(parents=True)
    keep.write_text("not BlanketGen's")
    assert main(["composite", str(out), "--originals", str(root), "--out", str(dest), "--quiet"]) == 0
    before = {p: p.read_bytes() for p in dest.rglob("*") if p.is_file()}
    gone = root / "imageFiles" / "fixture_seq" / "image_00002.jpg"
    gone.unlink()
    assert main(["composite", str(out), "--originals", str(root), "--out", str(dest), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and str(gone) in lines[0] and "missing original frame" in lines[0]
    assert {p: p.read_bytes() for p in dest.rglob("*") if p.is_file()} == before


def test_a_run_without_layers_writes_the_same_frames_and_no_layers_and_composite_says_so(run, tmp_path, capsys):
    root, with_layers = run
    _, out = _augment(tmp_path, layers=False, out="plain")
    assert _frames(out) == _frames(with_layers)  # the frames do not depend on output.layers
    assert not (out / "layers").exists()
    assert main(["composite", str(out), "--originals", str(root), "--out", str(tmp_path / "d"), "--quiet"]) == 2
    assert "output.layers is false" in capsys.readouterr().err


def test_a_layer_rounds_the_render_and_holds_no_colour_where_it_is_transparent():
    from blanketgen.composite import alpha_over, to_layer

    render = np.zeros((2, 3, 4), np.float32)
    render[0] = [0.5, 0.25, 1.0, 0.001]  # alpha under half a level: transparent
    render[1] = [0.2, 0.9, 1.2, 0.5]
    layer = to_layer(render)
    assert layer.dtype == np.uint8
    assert (layer[0] == 0).all()
    assert (layer[1] == [51, 230, 255, 128]).all()  # rounded, clipped, straight
    photo = np.full((2, 3, 3), 40, np.uint8)
    out = alpha_over(photo, layer)
    assert (out[0] == 40).all()
    assert (out[1] == np.rint(128 / 255 * np.array([51, 230, 255]) + (1 - 128 / 255) * 40)).all()
