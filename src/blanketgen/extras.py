"""Optional dependency groups (``pip install 'blanketgen[NAME]'``) and the one-line error a
command gives when it needs a group that is not installed.

``survey``, ``protocol``, ``evaluate``, ``report`` and ``preview`` need only the core;
simulating and rendering need ``blender``, the default body needs ``body`` (torch, anny),
``--body-model smpl`` needs ``smpl`` (torch, smplx), ``--executor ray`` needs ``ray``,
``render.backend: raster`` needs ``raster`` (moderngl), ``cloth.backend: newton`` needs ``newton``, ``baseline --model blazepose`` needs
``hpe`` (mediapipe), ``export webdataset`` needs ``webdataset``. ``make demo`` / ``make test``
install ``all``.
"""

from __future__ import annotations

import importlib

# The top-level module that proves each group is installed.
EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "blender": ("bpy",),
    "body": ("torch", "anny"),
    "smpl": ("torch", "smplx"),
    "ray": ("ray",),
    "raster": ("moderngl",),
    "newton": ("newton", "warp"),
    "hpe": ("mediapipe",),
    "webdataset": ("webdataset",),
}


class MissingExtra(ImportError):
    """A command needs an optional dependency group that is not installed."""


def missing_message(what: str, extra: str, module: str) -> str:
    return f"{what} needs the '{extra}' extra (module '{module}' is not installed): pip install 'blanketgen[{extra}]'"


def require(extra: str, what: str) -> None:
    """Raise MissingExtra naming ``extra`` unless its modules import."""
    for module in EXTRA_MODULES[extra]:
        try:
            importlib.import_module(module)
        except ImportError:
            raise MissingExtra(missing_message(what, extra, module)) from None
