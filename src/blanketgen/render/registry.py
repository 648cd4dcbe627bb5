"""Renderers by name (``render.backend``): the ``blanketgen.renderers`` entry points
(blanketgen.plugins). A renderer class says the ``RenderJob`` modes it draws (``modes``)
and may name the optional dependency group it needs (``extra``). Naming a backend imports
nothing.
"""

from __future__ import annotations

from blanketgen.plugins import load


def make_renderer(name: str, device: str = "cpu"):  # -> render.base.Renderer
    """The backend's renderer on ``device`` (cpu, cuda, cuda:N); a GPU that is not there is
    the backend's error, raised here."""
    return load("renderers", name, f"render.backend {name!r}")(device=device)


def check_mode(name: str, modes: frozenset[str], mode: str) -> None:
    """A job mode the backend cannot draw is an error naming the ones it can."""
    if mode not in modes:
        raise ValueError(f"render backend '{name}' cannot render mode '{mode}'; it renders {', '.join(sorted(modes))}")
