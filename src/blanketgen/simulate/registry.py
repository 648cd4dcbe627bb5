"""Cloth solvers by name (``cloth.backend``): the ``blanketgen.cloth`` entry points
(blanketgen.plugins), so the runner picks a new solver up from the config, without runner
edits. Naming a backend imports nothing: Blender loads only in the process that simulates.
"""

from __future__ import annotations

import inspect

from blanketgen.plugins import load


def make_cloth(name: str, device: str = "cpu"):  # -> simulate.base.ClothSimulator
    """A registered solver, or ``package.module:Class``; its class may name the optional
    dependency group it needs (``extra``).

    ``device`` (the run's ``--device``) goes to solvers whose constructor takes one."""
    cls = load("cloth", name, f"cloth.backend {name!r}")
    return cls(device=device) if "device" in inspect.signature(cls).parameters else cls()
