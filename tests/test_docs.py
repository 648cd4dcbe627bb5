"""The documentation a user reads: the generated configuration reference is current, the
site builds with mkdocs --strict, and the README stays short and links every command."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from blanketgen import config_reference

ROOT = Path(__file__).resolve().parents[1]


def test_configuration_reference_is_current():
    page = ROOT / "docs" / "reference" / "configuration.md"
    assert page.exists(), f"{page} is missing: run `{config_reference.COMMAND}`"
    assert page.read_text() == config_reference.render_markdown(), (
        f"{page.relative_to(ROOT)} is stale: regenerate it with `{config_reference.COMMAND}`"
    )


def test_configuration_reference_lists_every_field_with_its_range():
    text = config_reference.render_markdown()
    # Fields of every section and the top level, with their default and range as declared.
    assert "| `cloth.grid_quads` | `int` | `75` | 4 ≤ x ≤ 400 |" in text
    assert "| `qc.max_stretch` | `float` | `1.5` | 1.0 < x ≤ 100.0 |" in text
    assert '| `body_model` | `str` | `"anny"` | one of `anny`, `smpl`, `smplx` |' in text
    assert "| `output.size` | `tuple[int, int] \\| None` | `null` |" in text
    assert "| `cloth.newton.steps_per_frame` | `int` | `24` | 1 ≤ x ≤ 1000 |" in text  # a sub-section's
    for name in _leaves(config_reference.config.BlanketGenConfig):
        assert f"| `{name}` |" in text, f"{name} is not on the configuration page"


def _leaves(model, prefix: str = "") -> list[str]:
    """Every leaf field's dotted name, sub-sections (``cloth.blender``) included."""
    out = []
    for name, info in model.model_fields.items():
        nested = getattr(info.annotation, "model_fields", None)
        out += _leaves(info.annotation, f"{prefix}{name}.") if nested else [f"{prefix}{name}"]
    return out


def test_every_field_says_what_it_is():
    """A reader of the configuration page gets a description in every row (pydantic's own
    field info, not the page, so a blank cell cannot hide behind the renderer)."""

    def blank(model, prefix: str = "") -> list[str]:
        out = []
        for name, info in model.model_fields.items():
            if getattr(info.annotation, "model_fields", None):
                out += blank(info.annotation, f"{prefix}{name}.")
            elif not (info.description or "").strip():
                out.append(f"{prefix}{name}")
        return out

    assert blank(config_reference.config.BlanketGenConfig) == []


def test_unhashed_fields_are_marked():
    unhashed = getattr(config_reference.config, "UNHASHED", ())
    text = config_reference.render_markdown()
    for name in unhashed:
        row = next(line for line in text.splitlines() if line.startswith(f"| `{name}` |"))
        assert "*(not hashed)*" in row
    assert text.count("*(not hashed)*") == len(unhashed)


def test_check_exits_1_with_one_line_when_stale(tmp_path):
    page = tmp_path / "configuration.md"
    page.write_text("old\n")
    run = subprocess.run(
        [sys.executable, "-m", "blanketgen.config_reference", "--check", "--out", str(page)],
        check=False,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
    )
    assert run.returncode == 1
    assert run.stderr.strip().count("\n") == 0 and config_reference.COMMAND in run.stderr
    assert (
        subprocess.run(
            [sys.executable, "-m", "blanketgen.config_reference", "--out", str(page)],
            check=False,
            env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
        ).returncode
        == 0
    )
    assert page.read_text() == config_reference.render_markdown()


@pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("material") is None,
    reason="mkdocs and mkdocs-material are not installed (pip install 'blanketgen[docs]')",
)
def test_site_builds_strict(tmp_path):
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--quiet",
            "-f",
            str(ROOT / "mkdocs.yml"),
            "-d",
            str(tmp_path / "site"),
        ],
        check=False,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "site" / "reference" / "configuration" / "index.html").exists()


def test_readme_is_short_and_links_every_command():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    assert "make demo" in readme and "make test" in readme
    from blanketgen.cli import app

    commands = {c.name or (c.callback.__name__ if c.callback else "") for c in app.registered_commands}
    commands |= {g.name for g in app.registered_groups if g.name}
    assert len(commands) >= 10, commands
    for name in commands:
        page = f"docs/commands/{name}.md"
        assert (ROOT / page).exists(), f"no page for the command {name}"
        assert re.search(rf"\[`{name}`\]\({re.escape(page)}\)", readme), f"README does not link {page}"
