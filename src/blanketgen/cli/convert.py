"""``blanketgen convert``: a dataset's sequences as BlanketGen sequence files
(datasets.sequence_file), the input of ``augment --dataset sequence``."""

from __future__ import annotations

from pathlib import Path

import typer

from blanketgen.cli.common import app, fail
from blanketgen.datasets.pw3d import SPLITS

convert_app = typer.Typer(no_args_is_help=True, help="Convert a dataset into BlanketGen sequence files.")
app.add_typer(convert_app, name="convert")


@convert_app.command("pw3d")
def pw3d(
    pw3d_root: Path = typer.Option(..., "--pw3d-root", help="3DPW root with sequenceFiles/ and imageFiles/"),
    out: Path = typer.Option(..., "--out", help="folder for the sequence files, one <sequence>.npz each"),
    splits: str = typer.Option(",".join(SPLITS), "--splits", help="comma-separated: train,validation,test"),
    sequences: str | None = typer.Option(None, "--sequences", help="comma-separated sequence names"),
) -> None:
    """3DPW's sequence pickles as sequence files; the frames stay where they are (referenced
    relative to each file)."""
    from blanketgen.datasets.pw3d import list_sequences, read_sequence
    from blanketgen.datasets.sequence_file import SUFFIX, write_sequence_file
    from blanketgen.datasets.validate import DatasetError

    split_list = tuple(s.strip() for s in splits.split(",") if s.strip())
    names = {s.strip() for s in sequences.split(",")} if sequences else None
    written: dict[str, Path] = {}
    try:
        for split, pkl in list_sequences(pw3d_root, split_list, names):
            seq = read_sequence(pkl, split, pw3d_root)
            if seq.name in written:
                fail(f"{pkl}: sequence {seq.name} is also in {written[seq.name]}; not overwriting it")
            written[seq.name] = write_sequence_file(seq, out / f"{seq.name}{SUFFIX}")
            if seq.frames is None:
                typer.echo(f"{pkl}: no imageFiles/{seq.name}/ folder; written without frames", err=True)
    except DatasetError as err:
        fail(str(err))
    if not written:
        fail(f"{pw3d_root}: no sequence files under sequenceFiles/{{{','.join(split_list)}}}")
    typer.echo(f"{len(written)} sequence files in {out.resolve()}")
