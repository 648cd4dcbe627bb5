"""`blanketgen synth`'s contact sheet and report when quality control cut a blanketed
recording short: a tile shows a frame its own video has, or says it has none."""

import json

import numpy as np
from PIL import Image

from blanketgen.datasets.pw3d import IMAGE_NAME
from blanketgen.synth.recordings import balanced
from blanketgen.synth.run import shortfalls
from blanketgen.synth.sheet import BLANK, beat_frame, contact_sheet

SIZE = (160, 90)
TWIN, VIDEO = (200, 0, 0), (0, 200, 0)


def _fill(path, colour):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", SIZE, colour).save(path)


def _output(tmp_path, kept: dict[str, int | None]):
    """An output folder: every recording's twin (TWIN-coloured, beat 1 + 10 frames), the
    blanketed ones' first video holding ``kept[bip]`` frames (VIDEO-coloured; None: all of
    them) and its segments.json entry."""
    recs = balanced(1, [3], ["off", "full", "half"], ["green_heavy"], (120, 120), timings=2)
    segments = []
    for r in recs:
        n = beat_frame(r) + 10
        for f in range(n):
            _fill(tmp_path / "source" / "imageFiles" / r.name / IMAGE_NAME.format(f), TWIN)
        if r.bip == "off":
            continue
        m = n if kept[r.bip] is None else kept[r.bip]
        video = tmp_path / "augmented" / "imageFiles" / r.split / r.name / f"{r.name}_p0_f00000"
        for f in range(m):
            _fill(video / IMAGE_NAME.format(f), VIDEO)
        reason = "end_of_valid_frames" if m == n else "cloth_overstretched"
        segments.append({"sequence": r.name, "frames": m, "reason": reason})
    (tmp_path / "augmented" / "segments.json").write_text(json.dumps({"segments": segments}))
    return recs


def _tile_pixels(sheet, col):
    """The middle of column ``col``'s tile, left of any note, as (R, G, B) rows."""
    a = np.asarray(Image.open(sheet).convert("RGB"))
    x = col * (SIZE[0] + 4)
    return a[30:40, x + SIZE[0] - 20 : x + SIZE[0] - 5].reshape(-1, 3)


def test_a_tile_of_a_video_cut_before_beat_one_shows_that_video_s_last_frame_not_the_twin(tmp_path):
    recs = _output(tmp_path, {"full": 7, "half": 0})
    sheet = contact_sheet(tmp_path, recs, tmp_path / "sheet.png")
    # columns: off, full, half (BIPS order)
    assert np.all(np.abs(_tile_pixels(sheet, 0).astype(int) - TWIN).max(axis=1) < 30)  # BIP off: the twin
    assert np.all(np.abs(_tile_pixels(sheet, 1).astype(int) - VIDEO).max(axis=1) < 30)  # the cut video's own frame
    half = _tile_pixels(sheet, 2).astype(int)
    assert np.all(np.abs(half - BLANK).max(axis=1) < 30)  # no blanketed frame: a blank tile, not the twin


def test_the_report_names_each_recording_cut_short_with_its_frames_and_reason(tmp_path):
    recs = _output(tmp_path, {"full": 7, "half": None})
    short = shortfalls(tmp_path, recs)
    full = next(r for r in recs if r.bip == "full")
    assert [s.name for s in short] == [full.name]  # the half blanket kept every frame
    assert f"7 of {beat_frame(full) + 10} frames" in short[0].line() and "cloth_overstretched" in short[0].line()


def test_the_demo_preset_makes_the_same_recordings_of_a_movement_alone_as_in_the_whole_demo(tmp_path, monkeypatch):
    from blanketgen.cli import main
    from blanketgen.synth import run

    made: list[list] = []

    def fake_run(out, recordings, cfg, size, workers=1, progress=None):
        made.append(recordings)
        return run.SynthResult(recordings)

    monkeypatch.setattr(run, "run_synth", fake_run)
    for movements in ("all", "6,3"):
        assert (
            main(["synth", "--out", str(tmp_path / movements), "--preset", "demo", "--movements", movements, "--quiet"])
            == 0
        )
    whole, subset = made
    assert len(whole) == 24 and len(subset) == 6
    assert sorted(subset, key=lambda r: r.name) == sorted(
        [r for r in whole if r.movement in (3, 6)], key=lambda r: r.name
    )
