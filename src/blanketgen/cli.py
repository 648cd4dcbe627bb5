"""``blanketgen`` console script: demo, augment (and the evaluation and study tools)."""

from __future__ import annotations

import logging
import shutil
import sys
import time
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.logging import RichHandler
from rich.table import Table

from blanketgen.config import ConfigError, load_config
from blanketgen.datasets.pw3d import SPLITS, DatasetError

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Synthetic blanket occlusion for mocap datasets.")
# Tables stay readable when stderr is a file or a pipe (rich assumes 80 columns then).
console = Console(stderr=True, width=max(Console(stderr=True).width, 130))
log = logging.getLogger("blanketgen")


def _setup_logging(out: Path | None, quiet: bool) -> None:
    handlers: list[logging.Handler] = [RichHandler(console=console, show_path=False, level=logging.WARNING if quiet else logging.INFO)]
    if out is not None:
        (out / "logs").mkdir(parents=True, exist_ok=True)
        fh = logging.FileHandler(out / "logs" / "blanketgen.log")
        fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        fh.setLevel(logging.DEBUG)
        handlers.append(fh)
    logging.basicConfig(level=logging.DEBUG, handlers=handlers, force=True, format="%(message)s")
    for noisy in ("PIL", "matplotlib", "anny"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


def _size(value: Optional[str]) -> Optional[tuple[int, int]]:
    if value is None:
        return None
    try:
        w, h = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise typer.BadParameter(f"--size must be WIDTHxHEIGHT, e.g. 270x480, got {value!r}") from None
    return w, h


def _fail(message: str, code: int = 2) -> None:
    from rich.markup import escape

    console.print(f"[bold red]error:[/] {escape(message)}", soft_wrap=True, highlight=False)  # one line, greppable
    raise typer.Exit(code)


def _stage_table(times) -> Table:
    table = Table(title="seconds per frame, by stage")
    table.add_column("stage")
    table.add_column("s/frame", justify="right")
    table.add_column("total s", justify="right")
    for stage, spf in times.per_frame().items():
        table.add_row(stage, f"{spf:.2f}", f"{times.seconds[stage]:.1f}")
    return table


@app.command()
def augment(
    pw3d_root: Path = typer.Option(..., "--pw3d-root", help="3DPW root with sequenceFiles/ and imageFiles/"),
    out: Path = typer.Option(..., "--out", help="output folder (a new 3DPW root)"),
    splits: str = typer.Option(",".join(SPLITS), "--splits", help="comma-separated: train,validation,test"),
    sequences: Optional[str] = typer.Option(None, "--sequences", help="comma-separated sequence names"),
    body_model: Optional[str] = typer.Option(None, "--body-model", help="anny (default) or smpl"),
    smpl_dir: Optional[Path] = typer.Option(None, "--smpl-dir", help="folder with your SMPL model files"),
    config: Optional[Path] = typer.Option(None, "--config", help="YAML config (see README)"),
    max_frames: Optional[int] = typer.Option(None, "--max-frames", help="cap on original frames per sequence"),
    size: Optional[str] = typer.Option(None, "--size", help="output WxH (default: the original size)"),
    samples: Optional[int] = typer.Option(None, "--samples", help="Cycles samples per pixel"),
    seed: Optional[int] = typer.Option(None, "--seed", help="seed of the blanket colours"),
    workers: int = typer.Option(1, "--workers", min=1, max=1024, help="parallel worker processes, one Blender each"),
    executor: str = typer.Option("local", "--executor", help="local or ray"),
    ray_address: Optional[str] = typer.Option(None, "--ray-address", help="an existing Ray cluster (default: start a local one)"),
    render_gpus: float = typer.Option(0.0, "--render-gpus", min=0.0, max=8.0, help="GPUs each Ray render task asks for"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar; warnings and errors only"),
) -> None:
    """Augment a 3DPW-format root with simulated blankets (re-run the same command to resume)."""
    from blanketgen.runner.augment import Augmenter, RunInterrupted, prepare_output
    from blanketgen.runner.manifest import ManifestError
    from blanketgen.runner.progress import RunProgress
    from blanketgen.runner.report import report_tables

    try:
        cfg = load_config(config).with_overrides(**{
            "body_model": body_model, "smpl_dir": str(smpl_dir) if smpl_dir else None, "max_frames": max_frames,
            "size": _size(size), "render.samples": samples, "seed": seed,
        })
    except ConfigError as err:
        _fail(str(err))
    try:
        prepare_output(out, pw3d_root)  # before logs/ is made in it: refuse folders not ours
    except DatasetError as err:
        _fail(str(err))
    _setup_logging(out, quiet)
    split_list = tuple(s.strip() for s in splits.split(",") if s.strip())
    names = {s.strip() for s in sequences.split(",")} if sequences else None
    if executor not in ("local", "ray"):
        _fail(f"--executor {executor}: allowed local, ray")
    t = time.perf_counter()
    try:
        aug = Augmenter(cfg, workers=workers, executor=executor, ray_address=ray_address, render_gpus=render_gpus,
                        progress=None if quiet else RunProgress(console))
        result = aug.run(pw3d_root, out, split_list, names)
    except RunInterrupted as err:
        _fail(f"{err}; finished videos are kept in {out} and the jsons list them; re-run the same command to resume", code=130
              if str(err) == "interrupted" else 2)
    except (DatasetError, ConfigError, FileNotFoundError, ManifestError) as err:
        _fail(str(err))
    if not quiet:
        console.print(_stage_table(result.times))
        console.print(report_tables(result.report))
    frames = sum(s["frames"] for s in result.segments)
    resumed = f" ({result.skipped_segments} finished by an earlier run)" if result.skipped_segments else ""
    console.print(f"{len(result.segments)} videos{resumed}, {frames} frames in {time.perf_counter() - t:.0f} s")
    typer.echo(f"augmented dataset: {out.resolve()}")


@app.command()
def report(out: Path = typer.Argument(..., help="a BlanketGen output folder (an augmented root)")) -> None:
    """Print the run report of an augmented dataset (frames kept and dropped, by reason)."""
    from blanketgen.runner.report import load_report, report_tables

    try:
        data = load_report(out)
    except FileNotFoundError as err:
        _fail(str(err))
    Console(width=max(Console().width, 130)).print(report_tables(data))


@app.command()
def preview(
    out: Path = typer.Argument(..., help="a BlanketGen output folder (an augmented root)"),
    split: str = typer.Option("test", "--split", help="train, validation or test"),
    video: Optional[str] = typer.Option(None, "--video", help="one generated video, e.g. courtyard_basketball_00_p0_f00000"),
    file: Optional[Path] = typer.Option(None, "--out", help="folder, contact-sheet .png, or with --video an .mp4 (default DIR/preview)"),
    rows: int = typer.Option(6, "--rows", min=1, max=100, help="frames on the contact sheet"),
) -> None:
    """Draw the labels: masks and keypoints (visible / hidden by blanket / hidden by a body)."""
    from blanketgen.preview import PreviewError, write_preview

    try:
        written = write_preview(out, split, file, video, rows=rows)
    except PreviewError as err:
        _fail(str(err))
    for p in written:
        typer.echo(f"preview: {p.resolve()}")


@app.command()
def evaluate(
    gt: Path = typer.Option(..., "--gt", help="our HybrIK json (3D) or COCO keypoints json (2D)"),
    pred: Path = typer.Option(..., "--pred", help="predictions: json or npz (formats in the README)"),
    joints: str = typer.Option("h36m14", "--joints", help="3D joint set: h36m14 or smpl24"),
    out: Optional[Path] = typer.Option(None, "--out", help="folder for metrics.json, metrics.csv and plots"),
    pred_units: str = typer.Option("m", "--pred-units", help="3D prediction units: m or mm"),
    allow_missing: bool = typer.Option(False, "--allow-missing", help="evaluate the people that have a prediction"),
) -> None:
    """HPE error against the ground truth: all joints, visible vs hidden, by blanket coverage, per sequence."""
    from blanketgen.metrics.evaluate import EvaluationError, evaluate as run_eval, load_ground_truth, load_predictions, write_outputs

    if joints not in ("h36m14", "smpl24"):
        _fail(f"--joints {joints}: allowed h36m14, smpl24")
    if pred_units not in ("m", "mm"):
        _fail(f"--pred-units {pred_units}: allowed m, mm")
    try:
        truth = load_ground_truth(gt, joints)
        result = run_eval(truth, load_predictions(pred, truth, pred_units), allow_missing)
    except EvaluationError as err:
        _fail(str(err))
    Console(width=max(Console().width, 130)).print(_metrics_table(result))
    if out is not None:
        for p in write_outputs(result, out):
            typer.echo(f"wrote {p.resolve()}")


def _metrics_table(result: dict) -> Table:
    from blanketgen.metrics.evaluate import flat_rows

    is3d = result["kind"] == "3d"
    cols = ["mpjpe_mm", "pa_mpjpe_mm", "pck@150mm", "auc"] if is3d else ["pck@0.05", "nme"]
    table = Table(title=f"{result['people']} people, {'3D' if is3d else '2D'} ({len(result['joints'])} joints)"
                  + (f", {result['missing']} without prediction" if result["missing"] else ""))
    for c in ["group", "subset", "people", "joints", *cols]:
        table.add_column(c, justify="left" if c in ("group", "subset") else "right")
    for r in flat_rows(result):
        if r["group"] == "per_joint":
            continue
        vals = ["-" if c not in r else f"{r[c]:.1f}" if c.endswith("_mm") else f"{r[c]:.3f}" for c in cols]
        table.add_row(r["group"], r["subset"], str(r.get("people", "")), str(r.get("joints", 0)), *vals)
    return table


@app.command()
def demo(
    out: Path = typer.Option(Path("outputs/demo"), "--out", help="output folder"),
    frames: int = typer.Option(32, "--frames", min=2, max=600, help="frames of the knee-bend video"),
    size: str = typer.Option("270x480", "--size", help="WxH of the video"),
    samples: int = typer.Option(16, "--samples", min=1, max=4096, help="Cycles samples per pixel"),
    seed: int = typer.Option(0, "--seed", min=0, help="seed of the blanket colour"),
    workers: int = typer.Option(1, "--workers", min=1, max=64, help="parallel worker processes, one Blender each"),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Make a small 3DPW-format sequence, augment it, and write a before/after preview."""
    from blanketgen.body.anny_model import AnnyBody
    from blanketgen.preview import write_preview
    from blanketgen.runner.augment import Augmenter
    from blanketgen.runner.demo import DEMO_SPLIT, make_demo_source

    wh = _size(size)
    out.mkdir(parents=True, exist_ok=True)
    _setup_logging(out, quiet)
    t = time.perf_counter()
    try:
        cfg = load_config(None).with_overrides(**{"render.samples": samples, "seed": seed})
    except ConfigError as err:
        _fail(str(err))
    body = AnnyBody()
    log.info("writing the knee-bend source sequence (%d frames, %dx%d)", frames, *wh)
    src = make_demo_source(out / "source", frames, wh, samples, body=body)
    log.info("source written in %.0f s; augmenting", src.seconds)
    from blanketgen.runner.progress import RunProgress

    if (out / "augmented" / ".blanketgen").exists():  # the demo's own output: made anew each time
        shutil.rmtree(out / "augmented")
    t_aug = time.perf_counter()
    result = Augmenter(cfg, body=body, workers=workers, progress=None if quiet else RunProgress(console)).run(
        out / "source", out / "augmented", (DEMO_SPLIT,))
    t_aug = time.perf_counter() - t_aug
    frames_out = sum(s["frames"] for s in result.segments)
    previews = write_preview(out / "augmented", DEMO_SPLIT, out / "preview")
    wall = time.perf_counter() - t
    if not quiet:
        console.print(_stage_table(result.times))
    console.print(f"demo finished in {wall:.0f} s (source video {src.seconds:.0f} s; augment {t_aug:.0f} s for {frames_out} frames, "
                  f"{frames_out / max(t_aug, 1e-9):.3f} frames/s with {workers} worker{'s' if workers > 1 else ''})")
    typer.echo(f"source 3DPW root:    {(out / 'source').resolve()}")
    typer.echo(f"augmented 3DPW root: {(out / 'augmented').resolve()}")
    for p in previews:
        typer.echo(f"preview:             {p.resolve()}")


@app.command()
def survey(
    ratings: Path = typer.Argument(..., help="RATINGS.csv: respondent,recording,model,rating (0-10)"),
    recordings: Path = typer.Option(..., "--recordings", help="RECORDINGS.csv: recording,participant,bip,sequence,blanket"),
    out: Path = typer.Option(Path("survey_out"), "--out", help="folder for recordings.csv and summary.json"),
    baseline: Optional[str] = typer.Option(None, "--baseline", help="model whose ratings are subtracted"),
) -> None:
    """Tables 6.2 and 6.3: per-recording means and paired differences with 95 % CIs."""
    from blanketgen.study.survey import SurveyError, analyse, write_outputs

    try:
        per_recording, summary = analyse(ratings, recordings, baseline)
    except SurveyError as err:
        _fail(str(err))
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
        t.add_row(g, *(f"{s['means'][m]:.2f}" for m in models), f"{s['difference']:.2f} ± {s['ci95']:.2f}", str(s["n_pairs"]))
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
        _fail(str(err))
    for p in protocol.write_plan(recs, out):
        typer.echo(f"wrote {p}")
    if click_track:
        folder = Path(out).with_suffix("")
        folder = folder.with_name(folder.name + "_clicks")
        folder.mkdir(parents=True, exist_ok=True)
        for r in recs:
            protocol.click_track(r.bpm, folder / f"{r.name}.wav")
        typer.echo(f"wrote {len(recs)} click tracks to {folder}")


def main(argv: list[str] | None = None) -> int:
    try:
        rc = app(args=argv, standalone_mode=False)  # returns Exit's code instead of raising
    except typer.Exit as e:
        return e.exit_code
    except SystemExit as e:  # click's own usage errors
        return int(e.code or 0)
    except Exception as e:  # click exceptions print themselves
        import click

        if isinstance(e, click.ClickException):
            e.show()
            return e.exit_code
        raise
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":
    sys.exit(main())
