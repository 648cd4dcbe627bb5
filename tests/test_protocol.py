import csv
import wave
from collections import Counter

from blanketgen.cli import main
from blanketgen.study.protocol import plan


def test_each_participant_covers_blanket_and_bip_evenly():
    recs = plan(8, "IT01", seed=3)
    assert len(recs) == 8 * 27
    for code in {r.participant for r in recs}:
        mine = [r for r in recs if r.participant == code]
        assert len(mine) == 27
        assert set(Counter((r.bip, r.blanket) for r in mine).values()) == {3}
        assert sorted(Counter(r.movement for r in mine).values()) == [9, 9, 9]
    # Over 8 participants every movement sequence is recorded equally often.
    assert set(Counter(r.movement for r in recs).values()) == {27}
    assert all(30 <= r.bpm <= 120 for r in recs)
    r = recs[0]
    assert r.name.startswith(f"IT01mov{r.movement}blank{r.blanket}lights{r.lighting}hand{r.hand}")
    assert r.command == f"k4arecorder -d NFOV_2X2BINNED -r 30 {r.name}.mkv"
    assert {r.participant for r in recs} == {f"IT0{k}" for k in range(1, 9)}


def test_cli_writes_csv_xlsx_and_click_tracks(tmp_path):
    out = tmp_path / "plan.csv"
    assert (
        main(["protocol", "plan", "--participants", "1", "--first-code", "IT11", "--out", str(out), "--click-track"])
        == 0
    )
    rows = list(csv.DictReader(out.read_text().splitlines()))
    assert len(rows) == 27 and rows[0]["participant"] == "IT11"
    assert (tmp_path / "plan.xlsx").exists()
    wav = tmp_path / "plan_clicks" / f"{rows[0]['name']}.wav"
    with wave.open(str(wav)) as wf:
        seconds = wf.getnframes() / wf.getframerate()
    assert abs(seconds - 21 * 60 / int(rows[0]["bpm"])) < 0.01  # 20 timings + count-in
