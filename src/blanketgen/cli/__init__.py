"""``blanketgen`` console script. Each command lives in the module of its kind (``run``:
augment, demo, composite; ``convert``: datasets into sequence files; ``review``: report, preview, evaluate; ``study``: survey, protocol) and
imports what it needs when it runs (``export``: training formats), so the study and evaluation tools work without the
optional dependency groups (blanketgen.extras)."""

from __future__ import annotations

import sys

import typer

# typer vendors click: its exceptions are these, not the ``click`` package's.
from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError

from blanketgen.cli import annotate, convert, export, review, run, study, synth  # noqa: F401  (register the commands)
from blanketgen.cli.common import app


def _show_usage_error(e: UsageError) -> None:
    """Click's usage line and the reason, two plain lines on stderr."""
    if e.ctx is not None:
        print(e.ctx.get_usage(), file=sys.stderr)
    print(f"Error: {e.format_message()}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    try:
        rc = app(args=argv, standalone_mode=False)  # returns Exit's code instead of raising
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:  # Ctrl-C at a prompt
        print("Aborted!", file=sys.stderr)
        return 1
    except NoArgsIsHelpError as e:
        e.show()
        return e.exit_code
    except UsageError as e:
        _show_usage_error(e)
        return e.exit_code
    except ClickException as e:
        e.show()
        return e.exit_code
    return rc if isinstance(rc, int) else 0
