"""Plug-ins by entry point (blanketgen.plugins): a package that the test installs registers a
cloth backend, a renderer, an output format and a pose model; every worker process of
``--workers 2`` runs the backends, the run writes the format, and ``baseline`` runs the model."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

PLUGIN = '''
"""A cloth backend (the blanket at rest) and a renderer (the built-in raster one, named
through its entry point) that leave one marker file per process that ran them."""

import os
from pathlib import Path

import numpy as np


def _mark(kind):
    Path(os.environ["BGPLUG_MARKERS"], f"{kind}-{os.getpid()}").touch()


class StillCloth:
    def simulate(self, job, on_frame=None):
        _mark("cloth")
        for i in range(job.frames):
            if not on_frame(i, np.stack([b.rest_vertices.astype(np.float32) for b in job.blankets])):
                break


class MarkedRaster:
    modes = frozenset({"blanket", "source", "scene"})

    def __init__(self, device="cpu"):
        from blanketgen.render.registry import make_renderer

        self.inner = make_renderer("raster", device)

    def render(self, job, frames):
        _mark("render")
        yield from self.inner.render(job, frames)


def _videos(run):
    return {"videos": sorted(s.video for s in run.segments.segments)}


def _write_json(path, doc):
    import json

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc))


def _read_json(path):
    import json

    return json.loads(Path(path).read_text())


def _video_list():
    from blanketgen.annotate.formats import Format

    return Format("video_list", "video_list.json", False, _videos, _write_json, _read_json)


VIDEO_LIST = _video_list()


def centre_model():
    """A pose model that puts every keypoint at the bbox's centre."""
    _mark("pose")

    def run(rgb, bbox):
        x, y, w, h = bbox
        return np.tile([x + w / 2, y + h / 2, 1.0], (17, 1))

    return run
'''

PYPROJECT = """
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "bgplug"
version = "0.1"

[tool.setuptools]
py-modules = ["bgplug"]

[project.entry-points."blanketgen.cloth"]
still = "bgplug:StillCloth"

[project.entry-points."blanketgen.renderers"]
marked_raster = "bgplug:MarkedRaster"

[project.entry-points."blanketgen.formats"]
video_list = "bgplug:VIDEO_LIST"

[project.entry-points."blanketgen.pose_models"]
centre = "bgplug:centre_model"
"""


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("plugin")
    pkg = base / "bgplug"
    pkg.mkdir()
    (pkg / "pyproject.toml").write_text(textwrap.dedent(PYPROJECT))
    (pkg / "bgplug.py").write_text(textwrap.dedent(PLUGIN))
    site = base / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--target",
            str(site),
            str(pkg),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return site


@pytest.mark.slow  # several seconds: worker processes or a whole run
def test_a_plugin_installed_by_entry_point_runs_in_every_worker_process(plugin_site, tmp_path):
    pytest.importorskip("moderngl")
    from conftest import jsons_point_at_existing_images, write_fixture, write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    write_fixture(tmp_path / "pw3d", n_frames=4, size=(32, 48), subjects=2)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "cloth:\n  backend: still\nrender:\n  backend: marked_raster\nqc:\n  falloff_distance_m: 5.0\n"
        "schedule:\n  chunk_frames: 2\n"
    )
    markers = tmp_path / "markers"
    markers.mkdir()
    path = os.pathsep.join([str(plugin_site), str(SRC), os.environ.get("PYTHONPATH", "")])
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "blanketgen.cli",
            "augment",
            "--pw3d-root",
            str(tmp_path / "pw3d"),
            "--out",
            str(tmp_path / "out"),
            "--body-model",
            "smpl",
            "--smpl-dir",
            str(tmp_path / "smpl"),
            "--config",
            str(cfg),
            "--workers",
            "2",
            "--quiet",
        ],
        env={**os.environ, "PYTHONPATH": path, "BGPLUG_MARKERS": str(markers)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    ran = {kind: {int(p.name.split("-")[1]) for p in markers.glob(f"{kind}-*")} for kind in ("cloth", "render")}
    assert ran["cloth"] and ran["render"], ran
    assert proc.pid not in ran["cloth"] | ran["render"], "the plug-in ran in the driver, not in the workers"
    config = json.loads((tmp_path / "out" / "segments.json").read_text())["config"]
    assert (config["cloth"]["backend"], config["render"]["backend"]) == ("still", "marked_raster")
    assert len(json.loads((tmp_path / "out" / "json" / "3DPW_train.json").read_text())["images"]) == 8
    jsons_point_at_existing_images(tmp_path / "out")
    # The plug-in's output format is assembled with the built-in ones, from the same segments.
    videos = [s["video"] for s in json.loads((tmp_path / "out" / "segments.json").read_text())["segments"]]
    assert json.loads((tmp_path / "out" / "video_list.json").read_text()) == {"videos": sorted(videos)}
    # The plug-in's pose model runs by its entry-point name.
    done = subprocess.run(
        [sys.executable, "-m", "blanketgen.cli", "baseline", str(tmp_path / "out"), "--out", str(tmp_path / "b")]
        + ["--split", "train", "--model", "centre", "--quiet"],
        check=False,
        env={**os.environ, "PYTHONPATH": path, "BGPLUG_MARKERS": str(markers)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert list(markers.glob("pose-*")) and (tmp_path / "b" / "baseline.json").is_file()


def test_an_unknown_backend_is_one_line_listing_the_entry_point_names():
    from blanketgen.config import ConfigError, load_config_dict

    for section, name, allowed in (("cloth", "warp", "blender, newton"), ("render", "eevee", "cycles, raster")):
        with pytest.raises(ConfigError) as err:
            load_config_dict({section: {"backend": name}})
        lines = [m for m in str(err.value).splitlines() if f"{section}.backend" in m]
        assert (
            len(lines) == 1
            and f"{section}.backend {name!r} is not registered; allowed: {allowed}, or package.module:Class" in lines[0]
        ), str(err.value)


def test_a_backend_whose_optional_group_is_missing_names_the_extra(monkeypatch):
    from blanketgen.extras import MissingExtra
    from blanketgen.simulate.registry import make_cloth

    monkeypatch.delitem(sys.modules, "blanketgen.blender.cloth", raising=False)
    monkeypatch.setitem(sys.modules, "bpy", None)  # the module's own import fails
    with pytest.raises(
        MissingExtra, match=r"cloth\.backend 'blender' needs the 'blender' extra .*pip install 'blanketgen\[blender\]'"
    ):
        make_cloth("blender")
    monkeypatch.setitem(sys.modules, "warp", None)  # imported only when built: the class's ``extra`` names it
    with pytest.raises(
        MissingExtra, match=r"cloth\.backend 'newton' needs the 'newton' extra .*pip install 'blanketgen\[newton\]'"
    ):
        make_cloth("newton")
