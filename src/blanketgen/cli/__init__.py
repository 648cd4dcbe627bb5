"""``blanketgen`` console script. Each command lives in the module of its kind (``run``:
augment, demo; ``review``: report, preview, evaluate; ``study``: survey, protocol) and
imports what it needs when it runs (``export``: training formats), so the study and evaluation tools work without the
optional dependency groups (blanketgen.extras)."""

from __future__ import annotations

import typer

from blanketgen.cli import export, review, run, study, synth  # noqa: F401  (register the commands)
from blanketgen.cli.common import app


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

