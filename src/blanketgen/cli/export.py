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
        1000, "--shard-size", min=1, max=10_000_000, help="samples (annotated people, or clips) per shard"
    ),
    mix_original: float = typer.Option(
        0.0,
        "--mix-original",
        help="originals per augmented sample, in [0, 1]: round(R x N) blanket-free frames of the N augmented"
        " samples (or clips) are interleaved, every augmented one kept; originals are R / (1 + R) of the stream",
    ),
    originals: Path | None = typer.Option(
        None, "--originals", help="root of the original frames (imageFiles/); default: segments.json's pw3d_root"
    ),
    clip_length: int | None = typer.Option(
        None,
        "--clip-length",
        help="samples of T consecutive frames of one person in one video, in [1, 999]; a run's last < T frames"
        " are dropped",
    ),
    seed: int = typer.Option(0, "--seed", help="RNG seed: which originals are mixed in"),
) -> None:
    """webdataset tar shards, one sample per annotated person (or clip): jpg, hybrik.json,
    coco.json, meta.json."""
    from blanketgen.annotate.formats import FORMATS
    from blanketgen.annotate.people import FormatError
    from blanketgen.annotate.shards import ShardSource, shard_files
    from blanketgen.extras import MissingExtra, require

    if not 0.0 <= mix_original <= 1.0:
        fail(f"--mix-original must be in [0, 1] (originals per augmented sample), got {mix_original}")
    if clip_length is not None and not 1 <= clip_length <= 999:
        fail(f"--clip-length must be in [1, 999] frames, got {clip_length}")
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
            written = fmt.write(
                fmt.file(shards, s),
                fmt.build(ShardSource(out, s, shard_size, mix_original, clip_length, seed, originals)),
            )
        except FormatError as err:
            fail(f"{err}; the '{s}' shards in {shards} were left as they were")
        if not written:
            typer.echo(f"{s}: no annotated people, no shards written")
            continue
        files = shard_files(fmt.file(shards, s))
        typer.echo(
            f"{s}: {len(files)} shard{'s' if len(files) != 1 else ''} in {shards.resolve()} ({files[0].name} ...),"
            f" {written} sample{'s' if written != 1 else ''}"
        )
