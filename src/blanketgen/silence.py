"""Native libraries (Blender, TFLite) that print to the process's stdout or stderr from C:
a file descriptor sent to /dev/null for a while, C's own buffers flushed into it first."""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager


def _c_flush() -> None:
    try:
        ctypes.CDLL(None).fflush(None)  # C's stdio may buffer (bpy makes stderr buffered)
    except (OSError, AttributeError):
        pass


@contextmanager
def fd_silenced(fd: int) -> Iterator[None]:
    """Descriptor ``fd`` (1 or 2) to /dev/null inside the block."""
    (sys.stdout if fd == 1 else sys.stderr).flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        (sys.stdout if fd == 1 else sys.stderr).flush()
        _c_flush()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
