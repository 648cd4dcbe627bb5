"""``blanketgen annotate``: labels for real in-bed recordings (blanketgen.labelling)."""

from __future__ import annotations

from pathlib import Path

import typer

from blanketgen.cli.common import app, fail

annotate_app = typer.Typer(no_args_is_help=True, help="Annotate real in-bed recordings: prior, correction, export.")
app.add_typer(annotate_app, name="annotate")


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
