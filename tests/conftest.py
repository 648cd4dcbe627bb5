"""The tests' fixtures and tiers: heavy fixtures (the demo, anny), the markers they imply, and
the guard that keeps the unit tier light. The scene builders come from blanketgen.testing."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

from blanketgen.testing.scenes import (
    DETECTION_NOISE_PX_AT_1920,
    TPOSE,
    opencv_project,
    realistic_poses2d,
    smpl_fk,
    write_circling,
    write_fixture,
    write_standing,
)
from blanketgen.testing.smpl_toy import write_toy_smpl

# The scene builders live in blanketgen.testing (the benchmarks use them too); the tests
# import them from here as well.
__all__ = [
    "DETECTION_NOISE_PX_AT_1920",
    "TPOSE",
    "opencv_project",
    "realistic_poses2d",
    "smpl_fk",
    "write_circling",
    "write_fixture",
    "write_standing",
    "write_toy_smpl",
]

# What makes a test heavy, by marker (pyproject's [tool.pytest.ini_options] describes each):
# the fixtures that do that work, and the modules whose first import shows it was done.
HEAVY_FIXTURES = {
    "demo_out": ("slow", "blender", "anny", "mediapipe"),
    "anny_body": ("anny",),
    "page_path": ("browser",),
    "tiny_synth": ("anny",),
}
HEAVY_MODULES = {"bpy": "blender", "mediapipe": "mediapipe", "playwright": "browser"}
TIER_MARKERS = ("slow", "blender", "anny", "browser", "mediapipe")


# Parameters that name a Blender backend (cloth.backend, render.backend).
BLENDER_PARAMS = ("blender", "cycles")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark each test by the heavy fixtures it requests, directly or through another fixture,
    and ``blender`` where a parameter (its own or a fixture's) names a Blender backend."""
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        for fixture, markers in HEAVY_FIXTURES.items():
            if fixture in names:
                for marker in markers:
                    item.add_marker(marker)
        params = getattr(getattr(item, "callspec", None), "params", {})
        if any(isinstance(v, str) and v in BLENDER_PARAMS for v in params.values()):
            item.add_marker("blender")


class _AnnyBuilds:
    """Counts anny body builds in this process (the unit tier's guard below reads it)."""

    count = 0

    @classmethod
    def install(cls) -> None:
        from blanketgen.body.anny_model import AnnyBody

        build = AnnyBody.__init__

        def counted(self, *args, **kwargs) -> None:
            cls.count += 1
            build(self, *args, **kwargs)

        AnnyBody.__init__ = counted  # type: ignore[method-assign]


def pytest_configure(config: pytest.Config) -> None:
    _AnnyBuilds.install()


def _fail_if_in_the_unit_tier_but_heavy(item: pytest.Item, modules_before: set[str], builds_before: int) -> None:
    """Keep the unit tier light: a test with none of the tier markers that builds anny or
    first imports bpy, mediapipe or playwright in this process fails, naming the marker."""
    if any(item.get_closest_marker(m) is not None for m in TIER_MARKERS):
        return
    done = {
        marker
        for module, marker in HEAVY_MODULES.items()
        if sys.modules.get(module) is not None and module not in modules_before
    }
    if _AnnyBuilds.count > builds_before:
        done.add("anny")
    if done:
        pytest.fail(
            f"{item.nodeid} is in the unit tier but its work is heavy: mark it {', '.join(sorted(done))} "
            "(or request the fixture that does the work)",
            pytrace=False,
        )


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item: pytest.Item):
    modules, builds = set(sys.modules), _AnnyBuilds.count
    result = yield
    _fail_if_in_the_unit_tier_but_heavy(item, modules, builds)
    return result


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item):
    modules, builds = set(sys.modules), _AnnyBuilds.count
    result = yield
    _fail_if_in_the_unit_tier_but_heavy(item, modules, builds)
    return result


@pytest.fixture
def fixture_root(tmp_path: Path) -> Path:
    root = tmp_path / "pw3d"
    write_fixture(root)
    return root


@pytest.fixture(scope="session")
def demo_out(tmp_path_factory):
    """``blanketgen demo`` at its smallest on the Blender path (Blender cloth + Cycles, 3 frames,
    90x160, 2 samples), with its BlazePose baseline and HTML report; shared by every test that
    reads a real output, and so the suite's end-to-end run of the path chosen by name."""
    from blanketgen.cli import main

    out = tmp_path_factory.mktemp("demo")
    args = ["demo", "--out", str(out), "--frames", "3", "--size", "90x160", "--samples", "2", "--backend", "blender"]
    assert main([*args, "--quiet"]) == 0
    return out


@pytest.fixture(scope="session")
def anny_body():
    from blanketgen.body.anny_model import AnnyBody

    return AnnyBody()


def toy_smpl_config(smpl_dir: Path, **overrides):
    """The config of the runner tests on the toy SMPL (write_toy_smpl in ``smpl_dir``): a blanket
    that never counts as fallen off, segments two frames apart and a coarse grid, so quality
    control is quick; ``overrides`` (dotted names) on top."""
    from blanketgen.config import BlanketGenConfig

    base = {
        "body_model": "smpl",
        "smpl_dir": str(smpl_dir),
        "qc.falloff_distance_m": 5.0,
        "schedule.min_segment_stride": 2,
        "cloth.grid_quads": 20,
    }
    return BlanketGenConfig().with_overrides(**{**base, **overrides})


def snapshot(out: Path) -> dict:
    """Everything a user reads of an augmented root: every image by hash, the jsons,
    segments.json (less the input path) and report.json."""
    files = {
        str(p.relative_to(out)): hashlib.md5(p.read_bytes()).hexdigest()
        for p in sorted((out / "imageFiles").rglob("*"))
        if p.is_file()
    }
    jsons = {p.name: json.loads(p.read_text()) for p in sorted((out / "json").glob("*.json"))}
    seg = json.loads((out / "segments.json").read_text())
    seg.pop("pw3d_root")
    return {"files": files, "json": jsons, "segments": seg, "report": json.loads((out / "report.json").read_text())}


def jsons_point_at_existing_images(out: Path) -> None:
    for split_json in (out / "json").glob("3DPW_*.json"):
        for im in json.loads(split_json.read_text())["images"]:
            assert (out / "imageFiles" / im["sequence"] / im["file_name"]).exists()


def chromium() -> str:
    """Debian's chromium for the browser tests (.ci/run's system packages install it)."""
    import shutil

    for name in ("chromium", "chromium-browser"):
        if path := shutil.which(name):
            return path
    pytest.fail(
        "no chromium on PATH: the browser test needs Debian's chromium (.ci/run installs it: apt-get install chromium)"
    )
