"""A module of src/blanketgen as an earlier git revision has it, for benchmarks that time this
tree's code against a baseline in the same process."""

from __future__ import annotations

import subprocess
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def module_at(rev: str, path: str) -> types.ModuleType:
    """src/blanketgen/``path`` at git revision ``rev``, executed as a fresh module (its imports
    are this tree's: replace the names it took from other modules of ``rev`` by hand)."""
    source = subprocess.run(
        ["git", "show", f"{rev}:src/blanketgen/{path}"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    module = types.ModuleType(f"baseline_{Path(path).stem}")
    exec(compile(source, f"{rev}:{path}", "exec"), module.__dict__)  # noqa: S102 - our own history
    return module
