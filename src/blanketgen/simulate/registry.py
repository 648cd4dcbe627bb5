"""Cloth solvers by name (``cloth.backend``): a new solver registers here and the runner
picks it up from the config, without runner edits.

Entries are ``"module:Class"`` strings so that naming a backend imports nothing: Blender
loads only in the process that simulates.
"""

from __future__ import annotations

import inspect

from blanketgen.extras import load_object

CLOTH_BACKENDS: dict[str, str] = {
    "blender": "blanketgen.blender.cloth:BlenderCloth",
    "newton": "blanketgen.vbd.cloth:NewtonCloth",
}

# The optional dependency group each backend needs (a missing one is named in the error).
CLOTH_EXTRAS: dict[str, str] = {"blender": "blender", "newton": "newton"}


def register_cloth(name: str, target: str, extra: str | None = None) -> None:
    """Add a solver: ``target`` is ``"package.module:Class"`` whose instances have
    ``simulate(job, on_frame)`` (simulate.base.ClothSimulator)."""
    CLOTH_BACKENDS[name] = target
    if extra:
        CLOTH_EXTRAS[name] = extra


def make_cloth(name: str, device: str = "cpu"):  # -> simulate.base.ClothSimulator
    """A registered solver, or ``package.module:Class`` (how a solver outside BlanketGen
    reaches worker processes, where nothing of the driver's registrations exists).

    ``device`` (the run's ``--device``) goes to solvers whose constructor takes one."""
    if name not in CLOTH_BACKENDS and ":" not in name:
        raise ValueError(f"cloth.backend {name!r}: allowed {', '.join(sorted(CLOTH_BACKENDS))}, or package.module:Class")
    cls = load_object(CLOTH_BACKENDS.get(name, name), CLOTH_EXTRAS.get(name), f"cloth backend '{name}'")
    return cls(device=device) if "device" in inspect.signature(cls).parameters else cls()
