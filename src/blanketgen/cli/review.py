"""The commands that read an output folder: ``report``, ``preview``, ``evaluate``, ``baseline``."""

from __future__ import annotations

from pathlib import Path

import typer
from typer._click.exceptions import MissingParameter

from blanketgen.cli.common import app, console, fail, wide_console
from blanketgen.cli.slp import SUBJECTS_HELP, EvalSet, baseline_slp, evaluate_slp, refuse_outside
from blanketgen.cli.tables import baseline_table, metrics_table, report_table


@app.command()
def report(
    out: Path = typer.Argument(..., help="a BlanketGen output folder (an augmented root)"),
    html: bool = typer.Option(False, "--html", help="also write OUT/report/index.html, a page to browse the output"),
    baseline_dir: Path | None = typer.Option(
        None, "--baseline", help="with --html: a folder `blanketgen baseline` wrote (default OUT/baseline when present)"
    ),
) -> None:
    """Print the run report of an augmented dataset (frames kept and dropped, by reason); --html: a browsable page."""
    from blanketgen.annotate.formats import FORMATS
    from blanketgen.annotate.people import FormatError

    fmt = FORMATS["report"]
    try:
        data = fmt.read(fmt.file(out))
    except FormatError as err:
        fail(str(err))
    wide_console().print(report_table(data))
    if html:
        from blanketgen.browse.page import HtmlReportError, write_html_report

        try:
            page = write_html_report(out, baseline_dir)
        except HtmlReportError as err:
            fail(str(err))
        typer.echo(f"html report: {page.resolve()}")


@app.command()
def preview(
    out: Path = typer.Argument(..., help="a BlanketGen output folder (an augmented root)"),
    split: str = typer.Option("test", "--split", help="train, validation or test"),
    video: str | None = typer.Option(
        None, "--video", help="one generated video, e.g. courtyard_basketball_00_p0_f00000"
    ),
    file: Path | None = typer.Option(
        None, "--out", help="folder, contact-sheet .png, or with --video an .mp4 (default DIR/preview)"
    ),
    rows: int = typer.Option(6, "--rows", min=1, max=100, help="frames on the contact sheet"),
) -> None:
    """Draw the labels: masks and keypoints (visible / hidden by blanket / hidden by a body)."""
    from blanketgen.preview import PreviewError, write_preview

    try:
        written = write_preview(out, split, file, video, rows=rows)
    except PreviewError as err:
        fail(str(err))
    for p in written:
        typer.echo(f"preview: {p.resolve()}")


@app.command()
def evaluate(
    ctx: typer.Context,
    root: Path | None = typer.Argument(None, metavar="ROOT", help="with --dataset slp: the SLP root (holds danaLab/)"),
    dataset: EvalSet = typer.Option(
        EvalSet.output, "--dataset", help="output (--gt, --pred) or slp (ROOT, --predictions)"
    ),
    gt: Path | None = typer.Option(None, "--gt", help="our HybrIK json (3D) or COCO keypoints json (2D)"),
    pred: Path | None = typer.Option(None, "--pred", help="predictions: json or npz (formats in the README)"),
    predictions: Path | None = typer.Option(
        None, "--predictions", help="with --dataset slp: json list of {image_id, keypoints} (docs/datasets/slp.md)"
    ),
    subjects: str | None = typer.Option(None, "--subjects", help=SUBJECTS_HELP),
    split: str | None = typer.Option(None, "--split", help="with --dataset slp: train or test (SLP's split)"),
    joints: str = typer.Option("h36m14", "--joints", help="3D joint set: h36m14 or smpl24"),
    out: Path | None = typer.Option(None, "--out", help="folder for metrics.json, metrics.csv and plots"),
    pred_units: str = typer.Option("m", "--pred-units", help="3D prediction units: m or mm"),
    allow_missing: bool = typer.Option(False, "--allow-missing", help="evaluate the people that have a prediction"),
) -> None:
    """HPE error against the ground truth: all joints, visible vs hidden, by blanket coverage, per sequence;
    --dataset slp: PCKh and PCK per SLP cover condition."""
    if dataset is EvalSet.slp:
        refuse_outside(dataset, gt=gt, pred=pred)
        return evaluate_slp(root, predictions, subjects, split, out)
    refuse_outside(dataset, root=root, predictions=predictions, subjects=subjects, split=split)
    for value, name in ((gt, "--gt"), (pred, "--pred")):
        if value is None:
            raise MissingParameter(ctx=ctx, param_hint=f"'{name}'", param_type="option")
    assert gt is not None and pred is not None
    from blanketgen.metrics.evaluate import evaluate as run_eval
    from blanketgen.metrics.ground_truth import EvaluationError, load_ground_truth
    from blanketgen.metrics.outputs import write_outputs
    from blanketgen.metrics.predictions import load_predictions

    if joints not in ("h36m14", "smpl24"):
        fail(f"--joints {joints}: allowed h36m14, smpl24")
    if pred_units not in ("m", "mm"):
        fail(f"--pred-units {pred_units}: allowed m, mm")
    try:
        truth = load_ground_truth(gt, joints)
        result = run_eval(truth, load_predictions(pred, truth, pred_units), allow_missing)
    except EvaluationError as err:
        fail(str(err))
    wide_console().print(metrics_table(result))
    if out is not None:
        for p in write_outputs(result, out):
            typer.echo(f"wrote {p.resolve()}")


@app.command()
def baseline(
    out: Path = typer.Argument(
        ..., help="a BlanketGen output folder (an augmented root), or with --dataset slp the SLP root"
    ),
    dest: Path = typer.Option(..., "--out", help="folder for the COCO results, baseline.json and baseline.png"),
    dataset: EvalSet = typer.Option(EvalSet.output, "--dataset", help="output (a BlanketGen output) or slp"),
    split: str | None = typer.Option(
        None, "--split", help="train, validation or test (default test); slp: train or test"
    ),
    subjects: str | None = typer.Option(None, "--subjects", help=SUBJECTS_HELP),
    model: str = typer.Option(
        "blazepose", "--model", help="blazepose, or MODULE:FUNC: f(rgb, bbox) -> COCO-17 [x, y, score]"
    ),
    source_root: Path | None = typer.Option(
        None, "--source-root", help="the input 3DPW root (default: as segments.json records it)"
    ),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
) -> None:
    """Run a 2D pose model on the augmented frames and on their originals; PCK and NME, original vs augmented;
    --dataset slp: on SLP's uncover, cover1 and cover2 frames."""
    if dataset is EvalSet.slp:
        refuse_outside(dataset, source_root=source_root)
        return baseline_slp(out, dest, model, subjects, split, quiet)
    refuse_outside(dataset, subjects=subjects)
    split = split or "test"
    from rich.progress import Progress

    from blanketgen.extras import MissingExtra
    from blanketgen.hpe.baseline import BaselineError, run_baseline
    from blanketgen.hpe.models import load_model

    try:
        net = load_model(model)
    except (MissingExtra, ValueError, TypeError) as err:
        fail(str(err))
    with Progress(console=console, disable=quiet, transient=True) as bar:
        task = bar.add_task(f"{model} on {split}", total=None)
        try:
            run = run_baseline(
                out,
                dest,
                split,
                net,
                model,
                source_root,
                progress=lambda n, total: bar.update(task, completed=n, total=total),
            )
        except BaselineError as err:
            fail(str(err))
    summary = run.summary()
    wide_console().print(baseline_table(summary))
    wide_console().print(baseline_table(summary, per_joint=True))
    for p in run.files:
        typer.echo(f"wrote {p.resolve()}")
