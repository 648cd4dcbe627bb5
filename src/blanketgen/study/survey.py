"""The qualitative evaluation of section 6.3: rating-survey tables 6.2 and 6.3.

A pair is one respondent's ratings of one recording under both models; the difference is
the second model minus the first (sorted names, or ``baseline`` first), with a symmetric
95 % confidence interval from a two-tailed paired t-test (scipy).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

RATING_COLUMNS = ("respondent", "recording", "model", "rating")
RECORDING_COLUMNS = ("recording", "participant", "bip", "sequence", "blanket")


class SurveyError(ValueError):
    """A survey file that cannot be analysed, with the file, row and column named."""


def _read(path: Path, columns: tuple[str, ...]) -> list[dict]:
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            missing = set(columns) - set(reader.fieldnames or [])
            if missing:
                raise SurveyError(f"{path}: missing column(s) {', '.join(sorted(missing))}; needs {','.join(columns)}")
            return [dict(r, _row=i + 2) for i, r in enumerate(reader)]
    except OSError as err:
        raise SurveyError(f"{path}: cannot read ({err})") from None


@dataclass
class PairedSummary:
    means: dict[str, float]
    difference: float
    ci95: float
    n_pairs: int
    p_value: float


def paired(first: np.ndarray, second: np.ndarray, names: tuple[str, str]) -> PairedSummary:
    d = second - first
    n = len(d)
    if n < 2:
        raise SurveyError(f"need at least 2 pairs for a confidence interval, got {n}")
    res = stats.ttest_rel(second, first)
    lo, hi = res.confidence_interval(0.95)
    return PairedSummary(
        {names[0]: float(first.mean()), names[1]: float(second.mean())},
        float(d.mean()),
        float((hi - lo) / 2.0),
        n,
        float(res.pvalue),
    )


def analyse(ratings_csv: Path, recordings_csv: Path, baseline: str | None = None) -> tuple[list[dict], dict]:
    ratings = _read(ratings_csv, RATING_COLUMNS)
    recs = {r["recording"]: r for r in _read(recordings_csv, RECORDING_COLUMNS)}
    models = sorted({r["model"] for r in ratings})
    if len(models) != 2:
        raise SurveyError(
            f"{ratings_csv}: expected ratings of exactly two models, found {len(models)}: {', '.join(models)}"
        )
    if baseline is not None:
        if baseline not in models:
            raise SurveyError(f"--baseline {baseline} is not one of the models: {', '.join(models)}")
        models = [baseline] + [m for m in models if m != baseline]
    table: dict[tuple[str, str], dict[str, float]] = {}
    for r in ratings:
        try:
            value = float(r["rating"])
        except ValueError:
            raise SurveyError(f"{ratings_csv}, row {r['_row']}: rating {r['rating']!r} is not a number") from None
        if not 0 <= value <= 10:
            raise SurveyError(f"{ratings_csv}, row {r['_row']}: rating {value} outside 0-10")
        if r["recording"] not in recs:
            raise SurveyError(
                f"{ratings_csv}, row {r['_row']}: recording {r['recording']!r} is not in {recordings_csv}"
            )
        key = (r["respondent"], r["recording"])
        if r["model"] in table.setdefault(key, {}):
            raise SurveyError(
                f"{ratings_csv}, row {r['_row']}: respondent {r['respondent']} rated {r['recording']} with {r['model']} twice"
            )
        table[key][r["model"]] = value

    pairs = [(resp, rec, v[models[0]], v[models[1]]) for (resp, rec), v in table.items() if len(v) == 2]
    per_recording = []
    for rec in recs.values():
        vals = [(a, b) for _, r, a, b in pairs if r == rec["recording"]]
        if not vals:
            continue
        a, b = np.array(vals).T
        per_recording.append(
            {
                "recording": rec["recording"],
                "participant": rec["participant"],
                "bip": rec["bip"],
                "sequence": rec["sequence"],
                "blanket": rec["blanket"],
                models[0]: float(a.mean()),
                models[1]: float(b.mean()),
                "n_pairs": len(vals),
            }
        )
    summary = {}
    groups = sorted({recs[rec]["bip"] for _, rec, _, _ in pairs})
    for g in groups + ["Aggregate"]:
        sel = [(a, b) for _, rec, a, b in pairs if g == "Aggregate" or recs[rec]["bip"] == g]
        a, b = np.array(sel).T
        s = paired(a, b, (models[0], models[1]))
        summary[g] = {
            "means": s.means,
            "difference": s.difference,
            "ci95": s.ci95,
            "n_pairs": s.n_pairs,
            "p_value": s.p_value,
        }
    return per_recording, summary


def write_outputs(per_recording: list[dict], summary: dict, out: Path) -> list[Path]:
    import json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rec_path = out / "recordings.csv"
    with open(rec_path, "w", newline="") as fh:
        if per_recording:
            w = csv.DictWriter(fh, fieldnames=list(per_recording[0].keys()))
            w.writeheader()
            w.writerows(per_recording)
    sum_path = out / "summary.json"
    sum_path.write_text(json.dumps(summary, indent=2))
    return [rec_path, sum_path]
