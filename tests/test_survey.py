import csv
import json

import numpy as np
import pytest
from scipy import stats

from blanketgen.cli import main
from blanketgen.study.survey import SurveyError, analyse


def _write(tmp_path, rng_seed=0):
    rng = np.random.default_rng(rng_seed)
    recs = [
        ("IT01", "Half", "2", "1"),
        ("IT02", "Full", "6", "2"),
        ("IT03", "Half", "1", "3"),
        ("IT04", "Full", "4", "1"),
    ]
    with open(tmp_path / "rec.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["recording", "participant", "bip", "sequence", "blanket"])
        for i, r in enumerate(recs):
            w.writerow([f"rec{i}", *r])
    rows = []
    for resp in range(12):
        for i, (_, bip, _, _) in enumerate(recs):
            base = 7.0 if bip == "Half" else 2.0
            a = float(np.clip(base + rng.normal(0, 1.5), 0, 10))
            b = float(np.clip(a + 0.3 + rng.normal(0, 0.5), 0, 10))
            rows += [
                (f"r{resp}", f"rec{i}", "Pre-trained", round(a, 1)),
                (f"r{resp}", f"rec{i}", "Fine-tuned", round(b, 1)),
            ]
    with open(tmp_path / "ratings.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["respondent", "recording", "model", "rating"])
        w.writerows(rows)
    return rows


def test_summary_matches_scipy_paired_t(tmp_path):
    rows = _write(tmp_path)
    per_rec, summary = analyse(tmp_path / "ratings.csv", tmp_path / "rec.csv", baseline="Pre-trained")
    half = {"rec0", "rec2"}
    a = np.array([r[3] for r in rows if r[2] == "Pre-trained" and r[1] in half])
    b = np.array([r[3] for r in rows if r[2] == "Fine-tuned" and r[1] in half])
    d = b - a
    h = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d))
    s = summary["Half"]
    assert s["n_pairs"] == 24 and s["difference"] == pytest.approx(d.mean()) and s["ci95"] == pytest.approx(h)
    assert s["means"] == {"Pre-trained": pytest.approx(a.mean()), "Fine-tuned": pytest.approx(b.mean())}
    assert summary["Aggregate"]["n_pairs"] == 48
    assert len(per_rec) == 4 and per_rec[0]["participant"] == "IT01"
    # Without --baseline the first model is the first in sorted order: Fine-tuned.
    _, flipped = analyse(tmp_path / "ratings.csv", tmp_path / "rec.csv")
    assert flipped["Half"]["difference"] == pytest.approx(-d.mean())


def test_cli_writes_both_tables(tmp_path):
    _write(tmp_path)
    out = tmp_path / "out"
    assert (
        main(["survey", str(tmp_path / "ratings.csv"), "--recordings", str(tmp_path / "rec.csv"), "--out", str(out)])
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"Half", "Full", "Aggregate"}
    assert (out / "recordings.csv").read_text().startswith("recording,participant,bip")


def test_bad_rating_is_named(tmp_path):
    _write(tmp_path)
    text = (tmp_path / "ratings.csv").read_text().splitlines()
    text[3] = "r0,rec1,Pre-trained,11"
    (tmp_path / "ratings.csv").write_text("\n".join(text) + "\n")
    with pytest.raises(SurveyError, match=r"row 4: rating 11.0 outside 0-10"):
        analyse(tmp_path / "ratings.csv", tmp_path / "rec.csv")
