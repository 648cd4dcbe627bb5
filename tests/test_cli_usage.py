"""A usage error is click's usage line and the reason, exit code 2, no traceback: run through
the installed console script, on the code under test (PYTHONPATH = this checkout's src)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _script(*args: str) -> subprocess.CompletedProcess:
    script = Path(sys.executable).parent / "blanketgen"
    assert script.exists(), f"no console script beside {sys.executable}: pip install -e ."
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([str(script), *args], check=False, capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.parametrize(
    "args, usage, reason",
    [
        (["augment", "--bogus"], "Usage: blanketgen augment [OPTIONS]", "No such option: --bogus"),
        (["evaluate", "--pred", "p.json"], "Usage: blanketgen evaluate [OPTIONS] [ROOT]", "Missing option '--gt'"),
        (
            ["augment", "--pw3d-root", "r", "--out", "o", "--workers", "abc"],
            "Usage: blanketgen augment [OPTIONS]",
            "Invalid value for '--workers'",
        ),
        (["frobnicate"], "Usage: blanketgen [OPTIONS] COMMAND [ARGS]...", "No such command 'frobnicate'"),
        (["demo", "--backend", "seed"], "Usage: blanketgen demo [OPTIONS]", "'seed' is not one of 'blender', 'fast'"),
    ],
)
def test_a_usage_error_is_the_usage_line_and_the_reason_with_exit_code_2(args, usage, reason):
    proc = _script(*args)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert lines[0] == usage and lines[-1].startswith("Error: ") and reason in lines[-1], proc.stderr


def test_an_unknown_option_prints_exactly_two_lines():
    proc = _script("augment", "--bogus")
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 2, proc.stderr
