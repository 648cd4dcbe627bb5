"""Scale and reliability with the real pipeline (Blender, small frames): SIGKILL mid-run and
resume, several workers, Ray. Each run must give byte-identical frames and equal jsons."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from blanketgen.cli import main
from conftest import jsons_point_at_existing_images, snapshot

pytestmark = pytest.mark.slow

CONFIG = "cloth:\n  grid_quads: 20\nschedule:\n  settle_frames: 4\n  min_segment_stride: 2\n  chunk_frames: 2\nrender:\n  samples: 2\n"


@pytest.fixture(scope="module")
def two_people(tmp_path_factory):
    from conftest import write_fixture

    base = tmp_path_factory.mktemp("scale")
    root = base / "pw3d"
    write_fixture(root, n_frames=8, size=(48, 64), subjects=2)
    cfg = base / "c.yaml"
    cfg.write_text(CONFIG)
    ref = base / "ref"
    assert main(["augment", "--pw3d-root", str(root), "--out", str(ref), "--config", str(cfg), "--quiet"]) == 0
    return root, cfg, ref


def _cli(root, out, cfg, *extra):
    return [sys.executable, "-m", "blanketgen.cli", "augment", "--pw3d-root", str(root), "--out", str(out),
            "--config", str(cfg), "--quiet", *extra]


def test_sigkill_mid_run_then_resume_equals_an_uninterrupted_run(two_people, tmp_path):
    root, cfg, ref = two_people
    out = tmp_path / "out"
    proc = subprocess.Popen(_cli(root, out, cfg, "--workers", "2"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if list((out / "work").glob("*/chunk_*.json")):  # some frames rendered, the run not over
            break
        time.sleep(0.05)
    assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read().decode()[-500:]}"
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, no clean-up at all
    proc.wait()
    done_before = len(json.loads((ref / "segments.json").read_text())["segments"])
    import sqlite3

    finished = sqlite3.connect(out / "manifest.sqlite").execute("SELECT COUNT(*) FROM tasks WHERE kind = 'segment'").fetchone()[0]
    assert finished < done_before  # killed mid-way, not after the end

    rerun = subprocess.run(_cli(root, out, cfg), check=False, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert snapshot(out) == snapshot(ref)
    assert not list(out.rglob("*.partial"))
    images = json.loads((out / "json" / "3DPW_train.json").read_text())["images"]
    assert len({(im["video"], im["source_frame"]) for im in images}) == len(images)  # no duplicates


def test_demo_dataset_through_ray_equals_the_local_executor(tmp_path, anny_body):
    """Also with another render chunk size: 1 frame per Ray task against 8 locally."""
    from blanketgen.config import BlanketGenConfig
    from blanketgen.runner.demo import make_demo_source

    src = tmp_path / "source"
    make_demo_source(src, 3, (90, 160), BlanketGenConfig().with_overrides(**{"render.samples": 2}), body=anny_body)
    local, ray_out = tmp_path / "local", tmp_path / "ray"
    common = ["--pw3d-root", str(src), "--samples", "2", "--quiet"]
    assert main(["augment", "--out", str(local), *common]) == 0
    one_frame_tasks = tmp_path / "chunks.yaml"  # scheduling only: must not change the output
    one_frame_tasks.write_text("schedule:\n  chunk_frames: 1\n")
    assert main(["augment", "--out", str(ray_out), "--executor", "ray", "--workers", "2", "--config", str(one_frame_tasks),
                 *common]) == 0
    assert snapshot(ray_out) == snapshot(local)
    assert snapshot(local)["json"]["3DPW_test.json"]["images"]


def test_ctrl_c_stops_cleanly_and_the_run_resumes(two_people, tmp_path):
    root, cfg, ref = two_people
    out = tmp_path / "out"
    proc = subprocess.Popen(_cli(root, out, cfg, "--workers", "2"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not list((out / "work").glob("*/chunk_*.json")):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C sends: the driver and its workers
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 130, err[-2000:]
    assert "interrupted" in err and "re-run the same command" in err and "Traceback" not in err
    assert not list(out.rglob("*.partial"))
    jsons_point_at_existing_images(out)
    assert main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    assert snapshot(out) == snapshot(ref)
