"""Scale and reliability with the real pipeline (Blender, small frames): SIGKILL mid-run and
resume, several workers, Ray. Each run must give byte-identical frames and equal jsons."""

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from blanketgen.cli import main

from conftest import jsons_point_at_existing_images, snapshot

pytestmark = [pytest.mark.slow, pytest.mark.blender, pytest.mark.anny]  # augment on the default backend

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
    return [
        sys.executable,
        "-m",
        "blanketgen.cli",
        "augment",
        "--pw3d-root",
        str(root),
        "--out",
        str(out),
        "--config",
        str(cfg),
        "--quiet",
        *extra,
    ]


def _finished_segments(out) -> int:
    import sqlite3

    db = sqlite3.connect(out / "manifest.sqlite")
    try:
        return db.execute("SELECT COUNT(*) FROM tasks WHERE kind = 'segment'").fetchone()[0]
    finally:
        db.close()


def test_sigkill_at_seeded_points_then_resume_reuses_finished_work_and_equals_an_uninterrupted_run(
    two_people, tmp_path
):
    import random

    root, cfg, ref = two_people
    out = tmp_path / "out"
    total = len(json.loads((ref / "segments.json").read_text())["segments"])
    rng = random.Random(7)  # kill points: after 1-3 more render chunks each time
    finished, killed = [0], 0
    for attempt in range(3):
        before = set((out / "work").glob("*/chunk_*.json")) if out.exists() else set()
        wait_for = rng.randint(1, 3)
        proc = subprocess.Popen(
            _cli(root, out, cfg, "--workers", "2"),
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.time() + 300
        while time.time() < deadline and proc.poll() is None:
            if len(set((out / "work").glob("*/chunk_*.json")) - before) >= wait_for:
                break
            time.sleep(0.02)
        if proc.poll() is not None:  # the run finished before this kill point
            assert attempt > 0, f"the first run ended before it could be killed: {proc.stderr.read().decode()[-500:]}"
            break
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, no clean-up at all
        proc.wait()
        killed += 1
        finished.append(_finished_segments(out))
        assert finished[-1] >= finished[-2]  # what a killed run finished stays finished
    assert killed >= 1 and finished[-1] < total  # killed mid-way, not after the end

    rerun = subprocess.run(_cli(root, out, cfg), check=False, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    reuse = re.search(r"\((\d+) finished by an earlier run, (\d+) of the others' simulations reused\)", rerun.stderr)
    assert reuse, rerun.stderr[-2000:]
    videos, simulations = int(reuse.group(1)), int(reuse.group(2))
    assert videos == finished[-1]  # every video a killed run finished is reused, none redone
    assert videos + simulations >= 1  # and the kills left work to reuse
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
    assert (
        main(
            [
                "augment",
                "--out",
                str(ray_out),
                "--executor",
                "ray",
                "--workers",
                "2",
                "--config",
                str(one_frame_tasks),
                *common,
            ]
        )
        == 0
    )
    assert snapshot(ray_out) == snapshot(local)
    assert snapshot(local)["json"]["3DPW_test.json"]["images"]


# Runs the rest of argv with SIGINT as a shell started from a terminal leaves it (default,
# unblocked), whatever the test process passes on: in full-suite runs this session the
# interrupted driver twice finished its run instead (rc 0), never when the test ran alone.
FROM_A_TERMINAL = (
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT}); os.execv(sys.executable, [sys.executable, *sys.argv[1:]])"
)


def _sigint_state(pid: int) -> dict:
    """Whether process ``pid`` ignores, blocks or catches SIGINT (from /proc)."""
    bit = 1 << (signal.SIGINT - 1)
    try:
        with open(f"/proc/{pid}/status") as f:
            rows = dict(line.split(":", 1) for line in f.read().splitlines() if ":" in line)
    except OSError:
        return {}
    return {k: bool(int(rows[k], 16) & bit) for k in ("SigIgn", "SigBlk", "SigCgt") if k in rows}


def test_ctrl_c_stops_cleanly_and_the_run_resumes(two_people, tmp_path):
    root, cfg, ref = two_people
    out = tmp_path / "out"
    cli = _cli(root, out, cfg, "--workers", "2")
    proc = subprocess.Popen(
        [cli[0], "-c", FROM_A_TERMINAL, *cli[1:]],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Interrupted mid-run: once the cloth has streamed its first frames (blanket_*.npy), with
    # the rest of the simulation and every render still to do. Waiting for the first rendered
    # chunk raced the end of the run (19 s in all): twice the run had finished when SIGINT came.
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not list((out / "work").glob("*/blanket_*.npy")):
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    sigint = _sigint_state(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C sends: the driver and its workers
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 130, f"driver's SIGINT {sigint}; " + err[-2000:]
    assert "interrupted" in err and "re-run the same command" in err and "Traceback" not in err
    assert not list(out.rglob("*.partial"))
    jsons_point_at_existing_images(out)
    assert main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    assert snapshot(out) == snapshot(ref)


def test_cover_all_puts_a_blanket_over_each_person_in_one_video(two_people, tmp_path):
    from conftest import write_fixture

    _, cfg, _ = two_people
    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=4, size=(96, 64), subjects=2, spacing=0.9)  # both people in view
    out = tmp_path / "all"
    assert (
        main(
            ["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg), "--cover", "all", "--quiet"]
        )
        == 0
    )
    segs = json.loads((out / "segments.json").read_text())["segments"]
    assert segs and all(s["video"].startswith("fixture_seq_all_f") and s["person_id"] == -1 for s in segs)
    assert all(sorted(s["covered"]) == [0, 1] and set(s["reasons"]) == {"0", "1"} for s in segs)
    db = json.loads((out / "json" / "coco_keypoints_train.json").read_text())
    hidden = {a["person_id"]: 0 for a in db["annotations"]}
    for a in db["annotations"]:
        assert a["blanket_coverage"] is not None and a["blanket_coverage"] > 0.1, a["person_id"]  # in view, covered
        hidden[a["person_id"]] += len(a["hidden_by_blanket"])
    assert hidden[0] > 0 and hidden[1] > 0  # each person's joints are hidden by a blanket
    jsons_point_at_existing_images(out)
