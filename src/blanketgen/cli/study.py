"""The BlanketSet study tools: ``survey`` (Tables 6.2 and 6.3) and ``protocol plan`` (chapter 5)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from blanketgen.cli.common import app, console, fail


@app.command()
def survey(
    ratings: Path = typer.Argument(..., help="RATINGS.csv: respondent,recording,model,rating (0-10)"),
    recordings: Path = typer.Option(
        ..., "--recordings", help="RECORDINGS.csv: recording,participant,bip,sequence,blanket"
    ),
    out: Path = typer.Option(Path("survey_out"), "--out", help="folder for recordings.csv and summary.json"),
    baseline: str | None = typer.Option(None, "--baseline", help="model whose ratings are subtracted"),
) -> None:
    """Tables 6.2 and 6.3: per-recording means and paired differences with 95 % CIs."""
    from blanketgen.study.survey import SurveyError, analyse, write_outputs

    try:
        per_recording, summary = analyse(ratings, recordings, baseline)
    except SurveyError as err:
        fail(str(err))
    models = list(next(iter(summary.values()))["means"])
    t = Table(title="per recording (Table 6.2)")
    for col in ("participant", "bip", "sequence", "blanket", *models):
        t.add_column(col)
    for r in per_recording:
        t.add_row(r["participant"], r["bip"], r["sequence"], r["blanket"], *(f"{r[m]:.2f}" for m in models))
    console.print(t)
    t = Table(title="by BIP (Table 6.3)")
    for col in ("BIP", *models, "difference", "pairs"):
        t.add_column(col)
    for g, s in summary.items():
        t.add_row(
            g, *(f"{s['means'][m]:.2f}" for m in models), f"{s['difference']:.2f} ± {s['ci95']:.2f}", str(s["n_pairs"])
        )
    console.print(t)
    for p in write_outputs(per_recording, summary, out):
        typer.echo(f"wrote {p}")


protocol_app = typer.Typer(help="BlanketSet acquisition tools (chapter 5).", no_args_is_help=True)
app.add_typer(protocol_app, name="protocol")


@protocol_app.command("plan")
def protocol_plan(
    participants: int = typer.Option(..., "--participants", help="number of participants"),
    first_code: str = typer.Option("IT01", "--first-code", help="code of the first participant"),
    seed: int = typer.Option(0, "--seed", min=0),
    out: Path = typer.Option(..., "--out", help="plan file; .csv and .xlsx are written"),
    click_track: bool = typer.Option(False, "--click-track", help="a metronome WAV per recording"),
) -> None:
    """The recording plan: 27 recordings per participant, with k4arecorder commands."""
    from blanketgen.study import protocol

    try:
        recs = protocol.plan(participants, first_code, seed)
    except ValueError as err:
        fail(str(err))
    for p in protocol.write_plan(recs, out):
        typer.echo(f"wrote {p}")
    if click_track:
        folder = Path(out).with_suffix("")
        folder = folder.with_name(folder.name + "_clicks")
        folder.mkdir(parents=True, exist_ok=True)
        for r in recs:
            protocol.click_track(r.bpm, folder / f"{r.name}.wav")
        typer.echo(f"wrote {len(recs)} click tracks to {folder}")
