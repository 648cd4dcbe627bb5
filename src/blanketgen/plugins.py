"""Plug-ins by entry point: cloth backends, renderers, output formats and pose models are
found in the entry-point groups ``blanketgen.cloth``, ``blanketgen.renderers``,
``blanketgen.formats`` and ``blanketgen.pose_models`` of the installed distributions.

BlanketGen registers its own ones there too (pyproject.toml). The set comes from installed
metadata, so every worker process (local or Ray) sees the one the driver sees. An entry
point's value is ``"module:attr"``: naming a plug-in imports nothing until it is loaded.
"""

from __future__ import annotations

import importlib
from functools import cache
from importlib.metadata import entry_points
from typing import Any

from blanketgen.extras import EXTRA_MODULES, MissingExtra, missing_message, require

IMPORT_PATH = r"[A-Za-z_][\w.]*:[A-Za-z_]\w*"  # package.module:attr, a plug-in not installed as one


@cache
def registered(group: str) -> dict[str, str]:
    """name -> ``"module:attr"`` of the entry points in ``blanketgen.<group>``."""
    return {ep.name: ep.value for ep in entry_points(group=f"blanketgen.{group}")}


def allowed(group: str) -> str:
    """The names a user may give, for error messages."""
    names = sorted(registered(group))
    if not names:
        return f"none (no blanketgen.{group} entry points are installed: reinstall blanketgen, pip install -e .)"
    return ", ".join(names)


def _missing_module(err: BaseException | None) -> str | None:
    """The module an import failed on, also where a package re-raised it with its own message."""
    while err is not None:
        if isinstance(err, ImportError) and err.name:
            return err.name
        err = err.__cause__
    return None


def _extra_of(module: str | None) -> str | None:
    """The optional dependency group whose module ``module`` (a missing import) is."""
    top = (module or "").partition(".")[0]
    return next((extra for extra, mods in EXTRA_MODULES.items() if top in mods), None)


def load(group: str, name: str, what: str) -> Any:
    """The object a registered name (or ``package.module:attr``) points at. A missing
    optional dependency is a MissingExtra naming its group: found from the module that did
    not import, or from the object's ``extra`` attribute."""
    target = registered(group).get(name, name)
    if ":" not in target:
        raise ValueError(f"{what}: not registered; allowed: {allowed(group)}, or package.module:attr")
    module, _, attr = target.partition(":")
    try:
        obj = getattr(importlib.import_module(module), attr)
    except ImportError as err:
        missing = _missing_module(err)
        extra = _extra_of(missing)
        if extra is not None:
            raise MissingExtra(missing_message(what, extra, missing or module)) from None
        raise ValueError(f"{what}: cannot import {target} ({type(err).__name__}: {err})") from None
    except AttributeError as err:
        raise ValueError(f"{what}: cannot import {target} (AttributeError: {err})") from None
    extra = getattr(obj, "extra", None)
    if extra is not None:
        require(extra, what)
    return obj
