"""The ``--dataset slp`` mode of ``evaluate`` and ``baseline``: SLP's real blankets as the
evaluation set (datasets.slp, metrics.slp)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path

import typer

from blanketgen.cli.common import console, fail, wide_console
from blanketgen.cli.tables import slp_table

SUBJECTS_HELP = "with --dataset slp: LAB, LAB/N or LAB/N-M, comma-separated (default: every subject present)"


class EvalSet(str, Enum):
    """What ``evaluate`` and ``baseline`` score on: a BlanketGen output, or the SLP dataset."""

    output = "output"
    slp = "slp"


def refuse_outside(mode: EvalSet, **given: object) -> None:
    """One line for an option given to the mode it does nothing in (``--x_y`` from ``x_y``)."""
    for name, value in given.items():
        if value is not None:
            flag = name.replace("_", "-")
            fail(f"{'ROOT' if flag == 'root' else '--' + flag} does not apply to --dataset {mode.value}")


def _samples(root: Path | None, subjects: str | None, split: str | None) -> list:
    from blanketgen.datasets.slp import SLPError, read_samples, select_subjects

    if root is None:
        fail("--dataset slp needs ROOT, the SLP folder that holds danaLab/ (and simLab/)")
    try:
        return read_samples(root, select_subjects(root, subjects, split))
    except SLPError as err:
        fail(str(err))


def _show(table: dict, out: Path | None) -> None:
    from blanketgen.atomic import write_json_atomic

    wide_console().print(slp_table(table))
    wide_console().print(slp_table(table, per_joint=True))
    if out is not None:
        write_json_atomic(out / "slp_metrics.json", table)
        typer.echo(f"wrote {(out / 'slp_metrics.json').resolve()}")


def evaluate_slp(
    root: Path | None, predictions: Path | None, subjects: str | None, split: str | None, out: Path | None
) -> None:
    from blanketgen.datasets.slp import SLPError
    from blanketgen.metrics.slp import read_predictions, score

    if predictions is None:
        fail("--dataset slp needs --predictions FILE (a json list of {image_id, keypoints}; docs/datasets/slp.md)")
    samples = _samples(root, subjects, split)
    try:
        preds = read_predictions(predictions, samples)
    except SLPError as err:
        fail(str(err))
    _show({"dataset": "slp", "predictions": str(predictions), **score(samples, preds)}, out)


def baseline_slp(
    root: Path | None, dest: Path, model: str, subjects: str | None, split: str | None, quiet: bool
) -> None:
    from rich.progress import Progress

    from blanketgen.datasets.slp import SLPError
    from blanketgen.extras import MissingExtra
    from blanketgen.hpe.baseline import BaselineError
    from blanketgen.hpe.models import load_model
    from blanketgen.hpe.slp import run_slp_baseline

    samples = _samples(root, subjects, split)
    try:
        net = load_model(model)
    except (MissingExtra, ValueError, TypeError) as err:
        fail(str(err))
    with Progress(console=console, disable=quiet, transient=True) as bar:
        task = bar.add_task(f"{model} on SLP", total=len(samples))
        try:
            table, files = run_slp_baseline(
                samples, dest, net, model, progress=lambda n, total: bar.update(task, completed=n)
            )
        except (BaselineError, SLPError) as err:
            fail(str(err))
    _show(table, None)
    for p in files:
        typer.echo(f"wrote {p.resolve()}")
