"""A pickle loader that admits numpy arrays and builtin containers only.

3DPW ships its ground truth as pickles, and unpickling runs whatever callables the file
names. This unpickler resolves only the handful of globals that numpy needs to rebuild
arrays and scalars; anything else (``os.system``, ``builtins.eval``, a class) is refused
with the file and the global named.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any

_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
    ("builtins", "set"),
    ("builtins", "frozenset"),
    ("builtins", "complex"),
    ("builtins", "slice"),
    ("builtins", "bytearray"),
    ("_codecs", "encode"),  # latin-1 pickles of numpy bytes go through codecs.encode
    ("collections", "OrderedDict"),
}


class UnsafePickleError(ValueError):
    """The pickle names a global that is not an array or a builtin container."""


class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, file: io.BufferedIOBase, source: str, **kwargs: Any) -> None:
        super().__init__(file, **kwargs)
        self._source = source

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise UnsafePickleError(
            f"{self._source}: refused to load global '{module}.{name}'; "
            "only numpy arrays and builtin containers are allowed in a sequence file"
        )


def safe_load(path: Path | str, encoding: str = "latin1") -> Any:
    """Load ``path`` with the restricted unpickler (3DPW pickles are latin-1, Python 2)."""
    path = Path(path)
    with open(path, "rb") as fh:
        return _RestrictedUnpickler(fh, str(path), encoding=encoding).load()
