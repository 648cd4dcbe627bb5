"""The commands that simulate and render: ``augment`` and ``demo``; ``composite`` rebuilds frames from layers."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import typer
from rich.table import Table

from blanketgen.cli.common import (
    BACKEND_HELP,
    Preset,
    app,
    backend_overrides,
    console,
    fail,
    log,
    parse_size,
    setup_logging,
)
from blanketgen.config import ConfigError, load_config
from blanketgen.datasets.pw3d import SPLITS, DatasetError
from blanketgen.extras import MissingExtra
from blanketgen.runner.timing import StageTimes


def stage_table(times: StageTimes) -> Table:
    table = Table(title="seconds per frame, by stage")
    table.add_column("stage")
    table.add_column("s/frame", justify="right")
    table.add_column("total s", justify="right")
    for stage, spf in times.per_frame().items():
        table.add_row(stage, f"{spf:.2f}", f"{times.seconds[stage]:.1f}")
    return table


@app.command()
def augment(
    pw3d_root: Path | None = typer.Option(
        None, "--pw3d-root", help="3DPW root with sequenceFiles/ and imageFiles/ (--dataset pw3d)"
    ),
    out: Path = typer.Option(..., "--out", help="output folder (a new 3DPW root)"),
    dataset: str = typer.Option(
        "pw3d", "--dataset", help="pw3d (a 3DPW root), fit3d (a Fit3D root) or sequence (sequence files)"
    ),
    data_root: Path | None = typer.Option(
        None, "--root", help="the Fit3D root, holding <subset>/<subject>/ (--dataset fit3d)"
    ),
    subjects: str | None = typer.Option(None, "--subjects", help="comma-separated Fit3D subjects (default: all)"),
    actions: str | None = typer.Option(None, "--actions", help="comma-separated Fit3D actions (default: all)"),
    cameras: str | None = typer.Option(None, "--cameras", help="comma-separated Fit3D cameras (default: all four)"),
    sequences_dir: Path | None = typer.Option(
        None, "--sequences-dir", help="folder of sequence files, *.npz (--dataset sequence)"
    ),
    inputs: list[Path] | None = typer.Option(
        None, "--input", help="a sequence file (--dataset sequence); repeat for several"
    ),
    splits: str | None = typer.Option(
        None, "--splits", help="comma-separated: train,validation,test (default: all; a sequence file's own split)"
    ),
    sequences: str | None = typer.Option(None, "--sequences", help="comma-separated sequence names"),
    body_model: str | None = typer.Option(
        None, "--body-model", help="anny (default), smpl or smplx (SMPL-X, for Fit3D)"
    ),
    smpl_dir: Path | None = typer.Option(None, "--smpl-dir", help="folder with your SMPL (or SMPL-X) model files"),
    config: Path | None = typer.Option(None, "--config", help="YAML config (see README)"),
    max_frames: int | None = typer.Option(None, "--max-frames", help="cap on original frames per sequence"),
    size: str | None = typer.Option(None, "--size", help="output WxH (default: the original size)"),
    samples: int | None = typer.Option(None, "--samples", help="render samples per pixel"),
    seed: int | None = typer.Option(None, "--seed", help="seed of the blanket colours"),
    workers: int = typer.Option(1, "--workers", min=1, max=1024, help="parallel worker processes, one renderer each"),
    executor: str = typer.Option("local", "--executor", help="local or ray"),
    ray_address: str | None = typer.Option(
        None, "--ray-address", help="an existing Ray cluster (default: start a local one)"
    ),
    render_gpus: float = typer.Option(
        0.0, "--render-gpus", min=0.0, max=8.0, help="GPUs each Ray render task asks for"
    ),
    device: str | None = typer.Option(None, "--device", help="cpu (default), cuda or cuda:N: where the backends run"),
    backend: Preset | None = typer.Option(None, "--backend", help=BACKEND_HELP + " (default: the config's, fast)"),
    cover: str | None = typer.Option(
        None, "--cover", help="each (a video per subject) or all (every subject under its own blanket)"
    ),
    reference_json: Path | None = typer.Option(
        None, "--reference-json", help="HybrIK's 3DPW json folder (or one file for one split): copy its annotations"
    ),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar; warnings and errors only"),
) -> None:
    """Augment a 3DPW-format root, or sequence files, with simulated blankets (re-run the same command to resume)."""
    from blanketgen.cli.inputs import comma_list, select_input
    from blanketgen.cli.tables import report_table
    from blanketgen.runner.augment import Augmenter
    from blanketgen.runner.manifest import ManifestError
    from blanketgen.runner.output import RunInterrupted, prepare_output
    from blanketgen.runner.progress import RunProgress
    from blanketgen.runner.worker import one_torch_thread

    try:
        cfg = load_config(config).with_overrides(
            **{
                "body_model": body_model,
                "smpl_dir": str(smpl_dir) if smpl_dir else None,
                "max_frames": max_frames,
                "output.size": parse_size(size),
                "render.samples": samples,
                "seed": seed,
                "device": device,
                "reference_json": str(reference_json) if reference_json else None,
                "cover": cover,
                **backend_overrides(backend),
            }
        )
    except ConfigError as err:
        fail(str(err))
    split_list = tuple(s.strip() for s in splits.split(",") if s.strip()) if splits else None
    names = {s.strip() for s in sequences.split(",")} if sequences else None
    try:
        fit3d = (data_root, comma_list(subjects), comma_list(actions), comma_list(cameras))
        root, items = select_input(dataset, pw3d_root, sequences_dir, inputs or [], split_list, names, fit3d)
        prepare_output(out, root)  # before logs/ is made in it: refuse folders not ours
    except DatasetError as err:
        fail(str(err))
    setup_logging(out, quiet)
    t = time.perf_counter()
    one_torch_thread()  # the driver poses bodies too
    try:
        aug = Augmenter(
            cfg,
            workers=workers,
            executor=executor,
            ray_address=ray_address,
            render_gpus=render_gpus,
            progress=None if quiet else RunProgress(console),
        )
        result = aug.run(root, out, split_list or SPLITS, names, items)
    except RunInterrupted as err:
        fail(
            f"{err}; finished videos are kept in {out} and the jsons list them; re-run the same command to resume",
            code=130 if str(err) == "interrupted" else 2,
        )
    except (DatasetError, ConfigError, FileNotFoundError, ManifestError, MissingExtra, ValueError) as err:
        fail(str(err))
    if not quiet:
        console.print(stage_table(result.times))
        console.print(report_table(result.report))
    resumed = (
        f" ({result.skipped_segments} finished by an earlier run, {result.reused_simulations} of the others' "
        "simulations reused)"
        if result.skipped_segments or result.reused_simulations
        else ""
    )
    console.print(f"{len(result.segments)} videos{resumed}, {result.frames} frames in {time.perf_counter() - t:.0f} s")
    typer.echo(f"augmented dataset: {out.resolve()}")


@app.command()
def demo(
    out: Path = typer.Option(Path("outputs/demo"), "--out", help="output folder"),
    frames: int = typer.Option(32, "--frames", min=2, max=600, help="frames of the knee-bend video"),
    size: str = typer.Option("270x480", "--size", help="WxH of the video"),
    samples: int = typer.Option(16, "--samples", min=1, max=4096, help="render samples per pixel"),
    seed: int = typer.Option(0, "--seed", min=0, help="seed of the blanket colour"),
    workers: int = typer.Option(1, "--workers", min=1, max=64, help="parallel worker processes, one renderer each"),
    device: str = typer.Option("cpu", "--device", help="cpu, cuda or cuda:N: where the backends run"),
    backend: Preset = typer.Option(Preset.fast, "--backend", help=BACKEND_HELP),
    renderer: str | None = typer.Option(
        None,
        "--renderer",
        help="render.backend for the source video and the blanket layer, "
        "over --backend's: cycles (Blender) or raster (OpenGL, faster)",
    ),
    baseline: bool = typer.Option(
        True,
        "--baseline/--no-baseline",
        help="score BlazePose on the original and augmented frames, and write the HTML report",
    ),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Make a small 3DPW-format sequence, augment it, write a before/after preview, a pose-model baseline and an HTML report."""
    from blanketgen.body.factory import make_body_model
    from blanketgen.preview import write_preview
    from blanketgen.runner.augment import Augmenter
    from blanketgen.runner.demo import DEMO_SPLIT, make_demo_source
    from blanketgen.runner.progress import RunProgress
    from blanketgen.runner.worker import one_torch_thread

    wh = parse_size(size)
    assert wh is not None
    out.mkdir(parents=True, exist_ok=True)
    setup_logging(out, quiet)
    t = time.perf_counter()
    try:
        cfg = load_config(None).with_overrides(
            **{
                "render.samples": samples,
                "seed": seed,
                "device": device,
                **backend_overrides(backend),
                **({"render.backend": renderer} if renderer else {}),
            }
        )
        one_torch_thread()  # the driver poses bodies too
        body = make_body_model(cfg.body_model, cfg.smpl_dir)
        log.info("writing the knee-bend source sequence (%d frames, %dx%d)", frames, *wh)
        src = make_demo_source(out / "source", frames, wh, cfg, body=body)
    except (ConfigError, MissingExtra, ValueError) as err:
        fail(str(err))
    log.info("source written in %.0f s; augmenting", src.seconds)
    if (out / "augmented" / ".blanketgen").exists():  # the demo's own output: made anew each time
        shutil.rmtree(out / "augmented")
    t_aug = time.perf_counter()
    result = Augmenter(cfg, body=body, workers=workers, progress=None if quiet else RunProgress(console)).run(
        out / "source", out / "augmented", (DEMO_SPLIT,)
    )
    t_aug = time.perf_counter() - t_aug
    previews = write_preview(out / "augmented", DEMO_SPLIT, out / "preview")
    if not quiet:
        console.print(stage_table(result.times))
    page = _demo_baseline(out / "augmented", quiet) if baseline else None
    wall = time.perf_counter() - t
    console.print(
        f"demo finished in {wall:.0f} s (source video {src.seconds:.0f} s; augment {t_aug:.0f} s for {result.frames} "
        f"frames, {result.frames / max(t_aug, 1e-9):.3f} frames/s with {workers} worker{'s' if workers > 1 else ''})"
    )
    typer.echo(f"source 3DPW root:    {(out / 'source').resolve()}")
    typer.echo(f"augmented 3DPW root: {(out / 'augmented').resolve()}")
    for p in previews:
        typer.echo(f"preview:             {p.resolve()}")
    if page is not None:
        typer.echo(f"html report:         {page.resolve()}")


def _demo_baseline(augmented: Path, quiet: bool) -> Path | None:
    """BlazePose on the demo's frames (table printed with its time), then the HTML report."""
    from blanketgen.browse.page import write_html_report
    from blanketgen.cli.common import wide_console
    from blanketgen.cli.tables import baseline_table
    from blanketgen.hpe.baseline import run_baseline
    from blanketgen.hpe.models import load_model
    from blanketgen.runner.demo import DEMO_SPLIT

    try:
        model = load_model("blazepose")
    except MissingExtra as err:
        log.warning("no baseline: %s", err)
        return write_html_report(augmented)
    t = time.perf_counter()
    run = run_baseline(augmented, augmented / "baseline", DEMO_SPLIT, model, "blazepose")
    wide_console().print(baseline_table(run.summary()))
    console.print(f"baseline: {time.perf_counter() - t:.0f} s ({run.files[-2].resolve()})")
    return write_html_report(augmented)


@app.command()
def composite(
    out: Path = typer.Argument(..., help="an output folder of a run with output.layers: true"),
    originals: Path = typer.Option(..., "--originals", help="the original frames' root (3DPW: imageFiles/<sequence>/)"),
    dest: Path = typer.Option(..., "--out", help="folder for the rebuilt frames (imageFiles/<split>/...)"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
) -> None:
    """Rebuild the augmented frames from an output folder's blanket layers and the original frames."""
    from rich.progress import Progress

    from blanketgen.runner.recomposite import CompositeError, composite_folder

    with Progress(console=console, disable=quiet, transient=True) as bar:
        task = bar.add_task("compositing", total=None)
        try:
            n = composite_folder(out, originals, dest, lambda k, total: bar.update(task, completed=k, total=total))
        except (CompositeError, OSError) as err:
            fail(str(err))
    typer.echo(f"wrote {n} frames under {(dest / 'imageFiles').resolve()}")
