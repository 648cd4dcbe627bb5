"""Renderers by name (``render.backend``), with the ``RenderJob`` modes each supports.

Entries are ``"module:Class"`` strings so that naming a backend imports nothing.
"""

from __future__ import annotations

from blanketgen.extras import load_object

RENDER_BACKENDS: dict[str, str] = {
    "cycles": "blanketgen.blender.cycles:CyclesRenderer",
    "raster": "blanketgen.raster.renderer:RasterRenderer",
}
RENDER_EXTRAS: dict[str, str] = {"cycles": "blender", "raster": "raster"}
RENDER_MODES: dict[str, frozenset[str]] = {"cycles": frozenset({"blanket", "source", "scene"}),
                                           "raster": frozenset({"blanket", "source", "scene"})}


def register_renderer(name: str, target: str, modes: frozenset[str], extra: str | None = None) -> None:
    """Add a renderer: ``target`` is ``"package.module:Class"`` whose instances have
    ``render(job, frames)`` (render.base.Renderer) for the given job modes."""
    RENDER_BACKENDS[name] = target
    RENDER_MODES[name] = modes
    if extra:
        RENDER_EXTRAS[name] = extra


def make_renderer(name: str, device: str = "cpu"):  # -> render.base.Renderer
    """The backend's renderer on ``device`` (cpu, cuda, cuda:N); a GPU that is not there is
    the backend's error, raised here."""
    if name not in RENDER_BACKENDS and ":" not in name:
        raise ValueError(f"render.backend {name!r}: allowed {', '.join(sorted(RENDER_BACKENDS))}, or package.module:Class")
    return load_object(RENDER_BACKENDS.get(name, name), RENDER_EXTRAS.get(name), f"render backend '{name}'")(device=device)


def check_mode(name: str, mode: str) -> None:
    """A job mode the backend cannot draw is an error naming the ones it can."""
    modes = RENDER_MODES.get(name, frozenset())
    if mode not in modes:
        raise ValueError(f"render backend '{name}' cannot render mode '{mode}'; it renders {', '.join(sorted(modes))}")
