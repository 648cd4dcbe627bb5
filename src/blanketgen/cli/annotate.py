"""``blanketgen annotate``: labels for real in-bed recordings (labelling): ``prior`` makes the
first guess, ``serve`` is the page a person corrects it on, ``export`` writes COCO keypoints."""

from __future__ import annotations

from pathlib import Path

import typer

from blanketgen.cli.common import app, console, fail

annotate_app = typer.Typer(
    no_args_is_help=True, help="Annotate real in-bed recordings: a prior, a correction page, COCO export."
)
app.add_typer(annotate_app, name="annotate")


@annotate_app.command("prior")
def prior(
    recording: Path = typer.Argument(..., help="a folder of frames or a video file (an Azure Kinect .mkv too)"),
    out: Path = typer.Option(..., "--out", help="the annotation file to create (SQLite), e.g. ANN.sqlite"),
    twin: Path | None = typer.Option(
        None, "--twin", help="the same subject's blanket-free recording of the same movement"
    ),
    model: str = typer.Option(
        "blazepose", "--model", help="blazepose, or MODULE:FUNC: f(rgb, bbox) -> COCO-17 [x, y, score]"
    ),
    offset: float = typer.Option(0.0, "--offset", help="twin frames added to the time alignment"),
    plan: Path | None = typer.Option(
        None,
        "--plan",
        help="synth's recordings.json or a protocol plan CSV: both recordings' bpm, to align by tempo"
        " where the visible joints hardly move",
    ),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
) -> None:
    """The pose model on every frame, carried by optical flow into the frames it is unsure of,
    and with --twin the twin's keypoints for the joints the blanket covers."""
    from rich.progress import Progress

    from blanketgen.extras import MissingExtra
    from blanketgen.hpe.models import load_model
    from blanketgen.labelling.prior import (
        THRESHOLD,
        PriorError,
        check_out,
        detect,
        make_prior,
        open_twin,
        read_tempo,
        twin_error,
        write_prior,
    )
    from blanketgen.labelling.recording import Recording, RecordingError
    from blanketgen.labelling.store import StoreError
    from blanketgen.labelling.twin import TwinError, person_box

    try:
        check_out(out)
        rec = Recording.open(recording)
        twin_rec = open_twin(twin, rec) if twin is not None else None
        tempo = read_tempo(plan, (recording, twin)) if plan and twin else None
        net = load_model(model)
    except (PriorError, RecordingError, MissingExtra, ValueError, TypeError) as err:
        fail(str(err))
    with Progress(console=console, disable=quiet, transient=True) as bar:
        try:
            twin_points, box = None, None
            if twin_rec is not None:  # first: the twin, seen without a blanket, says where the person lies
                task = bar.add_task(f"{model} on the twin {twin_rec.path.name}", total=len(twin_rec))
                twin_xy, twin_conf = detect(twin_rec, net, model, lambda: bar.advance(task))
                twin_points = (twin_xy, twin_conf, twin_rec.fps)
                box = person_box(twin_xy, twin_conf, THRESHOLD, rec.size)
            task = bar.add_task(f"{model} on {recording.name}", total=len(rec))
            xy, conf = detect(rec, net, model, lambda: bar.advance(task), box)
            try:
                result = make_prior(rec, xy, conf, twin_points, tempo, offset)
            except TwinError as err:
                assert twin is not None
                raise twin_error(twin, err) from None
            facts = {"model": model, "twin": str(twin.resolve()) if twin else None, "offset": offset}
            write_prior(out, rec, result, facts)
        except (PriorError, RecordingError, StoreError) as err:
            fail(str(err))
    counts = ", ".join(f"{k} {v}" for k, v in result.facts["sources"].items())
    align = f"; twin aligned by {result.facts['alignment']}" if twin_rec is not None else ""
    typer.echo(f"{len(rec)} frames, keypoints by source: {counts}{align}")
    typer.echo(f"wrote {out.resolve()}")


@annotate_app.command("serve")
def serve(
    ann: Path = typer.Argument(..., help="the annotation file `annotate prior` wrote"),
    port: int = typer.Option(8765, "--port", help="port on 127.0.0.1, in [0, 65535] (0: any free one)"),
    recording: Path | None = typer.Option(
        None, "--recording", help="the recording's folder of frames or video (default: the one ANN names)"
    ),
    threshold: float = typer.Option(
        0.5, "--threshold", help="in [0, 1]: the key n jumps to the next frame with a keypoint below this confidence"
    ),
) -> None:
    """The correction page on localhost: drag keypoints, mark joints under the blanket, undo."""
    from blanketgen.labelling.recording import RecordingError
    from blanketgen.labelling.serve import ServeError
    from blanketgen.labelling.serve import serve as run
    from blanketgen.labelling.store import StoreError

    if not 0 <= port <= 65535:
        fail(f"--port must be in [0, 65535], got {port}")
    if not 0.0 <= threshold <= 1.0:
        fail(f"--threshold must be in [0, 1], got {threshold}")
    try:
        done = run(
            ann, recording, port, threshold, started=lambda url: typer.echo(f"correcting {ann} at {url} (Ctrl-C stops)")
        )
    except (StoreError, RecordingError, ServeError) as err:
        fail(str(err))
    typer.echo(
        f"stopped: {done['reviewed']} of {done['frames']} frames reviewed, {done['corrections']} correction{'' if done['corrections'] == 1 else 's'}"
    )


@annotate_app.command("export")
def export(
    ann: Path = typer.Argument(..., help="an annotation file (annotate prior)"),
    out: Path = typer.Option(..., "--out", help="the COCO keypoints json to write"),
) -> None:
    """COCO keypoints json of an annotation file: v = 2 visible, v = 1 hidden by the blanket
    (reads in pycocotools, and in evaluate as --gt)."""
    from blanketgen.labelling.export import export_coco
    from blanketgen.labelling.store import StoreError

    try:
        n = export_coco(ann, out)
    except StoreError as err:
        fail(str(err))
    typer.echo(f"{n} frames; wrote {out.resolve()}")
