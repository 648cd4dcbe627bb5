"""No lost work: resume after a crash, disk full, bad input (stand-in simulator and renderer)."""

import errno
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from blanketgen.config import OUTPUT_VERSION, BlanketGenConfig
from blanketgen.runner.augment import Augmenter
from blanketgen.runner.output import RunInterrupted

from conftest import jsons_point_at_existing_images, snapshot


class Still:
    """The blanket stays at rest: fast and deterministic."""

    def simulate(self, job, on_frame=None):
        for i in range(job.frames):
            if on_frame is not None and not on_frame(i, job.blankets[0].rest_vertices.astype(np.float32)[None].copy()):
                break


class Tinted:
    """A renderer whose frames depend on the frame: a half-transparent square, moving."""

    def __init__(self, fail_after=None, error=None):
        self.count, self.fail_after, self.error = 0, fail_after, error

    def render(self, job, frames):
        for fr in frames:
            if self.fail_after is not None and self.count >= self.fail_after:
                raise self.error
            self.count += 1
            h, w = job.intrinsics.height, job.intrinsics.width
            img = np.zeros((h, w, 4), np.float32)
            x = int(abs(fr.extrinsic[0, 3] * 10)) % (w - 8)
            img[4:20, x : x + 8] = (0.2, 0.5, 0.9, 0.7)
            yield img


@pytest.fixture
def setup(tmp_path):
    from blanketgen.body.smpl_model import SmplBody

    from conftest import toy_smpl_config, write_fixture, write_toy_smpl

    write_toy_smpl(tmp_path / "smpl")
    root = tmp_path / "pw3d"
    write_fixture(root, n_frames=10, size=(48, 64), subjects=2, valid=[1, 1, 1, 1, 0, 0, 1, 1, 1, 1])
    cfg = toy_smpl_config(
        tmp_path / "smpl",
        **{"schedule.min_segment_stride": 4, "schedule.chunk_frames": 2, "camera.max_gap_frames": 1},
    )
    return root, cfg, SmplBody(tmp_path / "smpl")


def test_a_crashed_run_resumes_to_the_same_result(tmp_path, setup):
    root, cfg, body = setup
    ref = Augmenter(cfg, body=body, simulator=Still(), renderer=Tinted()).run(root, tmp_path / "ref", ("train",))
    assert len(ref.segments) >= 4  # two subjects, several videos each

    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="render crashed"):
        Augmenter(
            cfg, body=body, simulator=Still(), renderer=Tinted(fail_after=7, error=RuntimeError("render crashed"))
        ).run(root, out, ("train",))
    assert not list((out / "imageFiles").rglob("*.partial"))  # the half-rendered video is not left behind
    jsons_point_at_existing_images(out)  # and the jsons list what was finished
    assert json.loads((out / "json" / "3DPW_train.json").read_text())["images"]
    resumed = Augmenter(cfg, body=body, simulator=Still(), renderer=Tinted()).run(root, out, ("train",))
    assert resumed.skipped_segments >= 1  # finished videos were not redone
    assert not list((out / "imageFiles").rglob("*.partial"))
    assert snapshot(out) == snapshot(tmp_path / "ref")
    images = json.loads((out / "json" / "3DPW_train.json").read_text())["images"]
    assert len({(im["video"], im["source_frame"]) for im in images}) == len(images)  # no duplicates
    again = Augmenter(cfg, body=body, simulator=Still(), renderer=Tinted()).run(root, out, ("train",))
    assert again.skipped_segments == len(ref.segments)  # a finished run is not redone at all


def test_disk_full_keeps_finished_videos_and_names_the_problem(tmp_path, setup, monkeypatch):
    root, cfg, body = setup
    from PIL import Image

    saved = {"n": 0}
    real_save = Image.Image.save

    def save(self, fp, *a, **k):
        saved["n"] += 1
        if saved["n"] > 5:
            raise OSError(errno.ENOSPC, "No space left on device", str(fp))
        return real_save(self, fp, *a, **k)

    monkeypatch.setattr(Image.Image, "save", save)
    out = tmp_path / "out"
    with pytest.raises(RunInterrupted, match="disk full.*re-run the same command"):
        Augmenter(cfg, body=body, simulator=Still(), renderer=Tinted()).run(root, out, ("train",))
    monkeypatch.setattr(Image.Image, "save", real_save)
    result = Augmenter(cfg, body=body, simulator=Still(), renderer=Tinted()).run(root, out, ("train",))
    assert result.skipped_segments >= 1
    jsons_point_at_existing_images(out)


def test_another_config_in_the_same_folder_is_refused_in_one_line_naming_what_differs(tmp_path, setup, capsys):
    from blanketgen.cli import main

    root, cfg, body = setup
    out = tmp_path / "out"
    Augmenter(cfg, body=body, simulator=Still(), renderer=Tinted()).run(root, out, ("train",))
    before = snapshot(out)
    other = json.loads(cfg.model_dump_json())
    other["seed"], other["cloth"]["newton"]["steps_per_frame"] = 7, 20
    cfg_file = tmp_path / "other.yaml"
    cfg_file.write_text(json.dumps(other))
    rc = main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg_file), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert (
        "cloth.newton.steps_per_frame 24 -> 20" in err
        and "seed 0 -> 7" in err
        and f"output version {OUTPUT_VERSION}, now {OUTPUT_VERSION}" in err
    )
    assert snapshot(out) == before


def _pkl(root: Path) -> Path:
    return next((root / "sequenceFiles" / "train").glob("*.pkl"))


@pytest.mark.parametrize(
    "damage",
    [
        "nan_pose",
        "short_trans",
        "wrong_shape",
        "missing_frame",
        pytest.param("truncated_jpeg", marks=pytest.mark.blender),  # read after Cycles renders
        "truncated_pickle",
    ],
)
def test_bad_input_is_one_line_naming_the_file_and_earlier_output_survives(tmp_path, setup, damage, capsys):
    from blanketgen.cli import main

    root, cfg, body = setup
    out = tmp_path / "out"
    Augmenter(cfg, body=body, simulator=Still(), renderer=Tinted()).run(root, out, ("train",))
    before = snapshot(out)
    if damage in ("missing_frame", "truncated_jpeg"):  # the finished videos do not need the frames again: a new run
        out = tmp_path / "out2"
    pkl = _pkl(root)
    data = pickle.loads(pkl.read_bytes(), encoding="latin1")
    images = sorted((root / "imageFiles" / "fixture_seq").glob("*.jpg"))
    if damage == "nan_pose":
        data["poses"][0][3, 5] = np.nan
    elif damage == "short_trans":
        data["trans"][1] = data["trans"][1][:-2]
    elif damage == "wrong_shape":
        data["poses"][0] = data["poses"][0][:, :60]
    elif damage == "missing_frame":
        images[4].unlink()
    elif damage == "truncated_jpeg":
        images[3].write_bytes(images[3].read_bytes()[:200])
    if damage == "truncated_pickle":
        pkl.write_bytes(pkl.read_bytes()[:100])
    elif damage in ("nan_pose", "short_trans", "wrong_shape"):
        pkl.write_bytes(pickle.dumps(data))
    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text(json.dumps(json.loads(cfg.model_dump_json())))
    rc = main(["augment", "--pw3d-root", str(root), "--out", str(out), "--config", str(cfg_file), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert str(pkl) in err or "image_0000" in err
    assert not list(out.rglob("*.partial"))
    if out.name == "out":
        assert snapshot(out) == before  # nothing already written is lost
    else:
        jsons_point_at_existing_images(out)


def test_an_interrupted_process_pool_is_gone_before_the_interpreter_exits():
    """After Ctrl-C the driver stops its workers without waiting for their task. Python 3.11's
    exit hook then writes to the pool's wake-up pipe while the pool's manager thread may be
    closing it (an OSError traceback after the "interrupted" line, seen in CI): by the time
    ``shutdown`` returns, the workers and that thread must be gone."""
    import time

    from blanketgen.runner.executors import ProcessExecutor

    executor = ProcessExecutor(BlanketGenConfig(), workers=1)
    busy = executor.pool.submit(time.sleep, 60)  # a long render, as far as the pool knows
    deadline = time.time() + 60
    while not busy.running() and time.time() < deadline:
        time.sleep(0.05)
    workers = list(executor.pool._processes.values())
    manager = executor.pool._executor_manager_thread
    started = time.time()
    executor.shutdown(wait=False)
    assert time.time() - started < 30  # did not wait for the task
    assert not any(p.is_alive() for p in workers)
    assert not manager.is_alive()
