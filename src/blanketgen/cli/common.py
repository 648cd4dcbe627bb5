"""What every ``blanketgen`` command shares: the Typer app, the console, logging set-up,
one-line errors, and option parsing."""

from __future__ import annotations

import logging
from enum import Enum
from pathlib import Path
from typing import NoReturn

import typer
from rich.console import Console
from rich.logging import RichHandler

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Synthetic blanket occlusion for mocap datasets.")
# Tables stay readable when stderr is a file or a pipe (rich assumes 80 columns then).
console = Console(stderr=True, width=max(Console(stderr=True).width, 130))
log = logging.getLogger("blanketgen")


def setup_logging(out: Path | None, quiet: bool) -> None:
    handlers: list[logging.Handler] = [
        RichHandler(console=console, show_path=False, level=logging.WARNING if quiet else logging.INFO)
    ]
    if out is not None:
        (out / "logs").mkdir(parents=True, exist_ok=True)
        fh = logging.FileHandler(out / "logs" / "blanketgen.log")
        fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        fh.setLevel(logging.DEBUG)
        handlers.append(fh)
    logging.basicConfig(level=logging.DEBUG, handlers=handlers, force=True, format="%(message)s")
    for noisy in ("PIL", "matplotlib", "anny"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


def parse_size(value: str | None) -> tuple[int, int] | None:
    if value is None:
        return None
    try:
        w, h = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise typer.BadParameter(f"--size must be WIDTHxHEIGHT, e.g. 270x480, got {value!r}") from None
    return w, h


def fail(message: str, code: int = 2) -> NoReturn:
    from rich.markup import escape

    console.print(f"[bold red]error:[/] {escape(message)}", soft_wrap=True, highlight=False)  # one line, greppable
    raise typer.Exit(code)


def wide_console() -> Console:
    """For tables printed on stdout."""
    return Console(width=max(Console().width, 130))


class Preset(str, Enum):
    """``--backend``: the Blender path (Blender cloth + Cycles) or the fast one (newton's VBD
    cloth on warp + the OpenGL raster renderer). Each sets both backends; a config file's
    other settings stay."""

    blender = "blender"
    fast = "fast"


BACKEND_PRESETS: dict[Preset, dict[str, str]] = {
    Preset.blender: {"cloth.backend": "blender", "render.backend": "cycles"},
    Preset.fast: {"cloth.backend": "newton", "render.backend": "raster"},
}
BACKEND_HELP = (
    "blender (Blender cloth + Cycles) or fast (newton VBD cloth + raster): sets cloth.backend and render.backend"
)


def backend_overrides(backend: Preset | None) -> dict[str, str]:
    """The config overrides of ``--backend`` (none without it)."""
    return {} if backend is None else dict(BACKEND_PRESETS[backend])
