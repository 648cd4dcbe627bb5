"""``blanketgen export``: an output folder in the layouts trainers stream from."""

from __future__ import annotations

from pathlib import Path

import typer

from blanketgen.cli.common import app, fail

export_app = typer.Typer(no_args_is_help=True, help="Write an output folder in a training format.")
app.add_typer(export_app, name="export")


@export_app.command("webdataset")
def webdataset(
    out: Path = typer.Argument(..., help="a BlanketGen output folder (an augmented root)"),
    shards: Path = typer.Option(..., "--out", help="folder for the tar shards"),
    split: str = typer.Option(
        "train,validation,test", "--split", help="split(s), comma-separated; absent ones are skipped"
    ),
    shard_size: int = typer.Option(
        1000, "--shard-size", min=1, max=10_000_000, help="samples (annotated people) per shard"
    ),
) -> None:
    """webdataset tar shards, one sample per annotated person: jpg, hybrik.json, coco.json."""
    from blanketgen.annotate.formats import FORMATS
    from blanketgen.annotate.people import FormatError
    from blanketgen.annotate.shards import ShardSource, shard_files
    from blanketgen.extras import MissingExtra, require

    try:
        require("webdataset", "export webdataset")
    except MissingExtra as err:
        fail(str(err))
    fmt = FORMATS["webdataset"]
    names = [s.strip() for s in split.split(",") if s.strip()]
    present = [s for s in names if FORMATS["coco_keypoints"].file(out, s).exists()]
    if not present:
        fail(f"{out}: no split of {', '.join(names)} (no json/coco_keypoints_<split>.json there)")
    for s in present:
        try:
            written = fmt.write(fmt.file(shards, s), fmt.build(ShardSource(out, s, shard_size)))
        except FormatError as err:
            fail(f"{err}; the '{s}' shards in {shards} were left as they were")
        if not written:
            typer.echo(f"{s}: no annotated people, no shards written")
            continue
        files = shard_files(fmt.file(shards, s))
        typer.echo(
            f"{s}: {len(files)} shard{'s' if len(files) != 1 else ''} in {shards.resolve()} ({files[0].name} ...)"
        )
