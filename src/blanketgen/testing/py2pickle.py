"""Pickles as Python 2's cPickle writes them (protocol 2): ``str`` as BINSTRING bytes,
globals under their Python 2 names (``copy_reg``, ``__builtin__``), numpy arrays through
``numpy.core.multiarray._reconstruct`` with their raw bytes as a Python 2 ``str``. The
real 3DPW sequence files and SMPL model files are of this kind; Python 3's own protocol 2
writes bytes through ``_codecs.encode`` instead, which those files never contain."""

from __future__ import annotations

import io
import pickle
import struct
from typing import Any, ClassVar

_PurePickler: Any = (
    pickle._Pickler
)  # the pure-Python pickler: its dispatch table can be changed (typeshed omits its internals)


class Py2Pickler(_PurePickler):
    dispatch: ClassVar[dict] = dict(pickle._Pickler.dispatch)

    def __init__(self, file) -> None:
        super().__init__(file, protocol=2, fix_imports=True)

    def _binstring(self, data: bytes) -> None:
        if len(data) < 256:
            self.write(pickle.SHORT_BINSTRING + bytes([len(data)]) + data)
        else:
            self.write(pickle.BINSTRING + struct.pack("<i", len(data)) + data)

    def save_bytes(self, obj: bytes) -> None:
        self._binstring(obj)
        self.memoize(obj)

    def save_str(self, obj: str) -> None:  # Python 2 code writes str (bytes), not unicode
        self._binstring(obj.encode("latin-1"))
        self.memoize(obj)

    dispatch[bytes] = save_bytes
    dispatch[str] = save_str

    def save_global(self, obj, name=None) -> None:
        """Stand-in classes name the Python 2 global they play (``py2_global``)."""
        target = getattr(obj, "py2_global", None)
        if target is None:
            return super().save_global(obj, name)
        module, qualname = target
        self.write(pickle.GLOBAL + module.encode() + b"\n" + qualname.encode() + b"\n")
        self.memoize(obj)


class Ch:
    """Plays chumpy.ch.Ch: pickled as Python 2 pickled it, through copy_reg._reconstructor."""

    py2_global = ("chumpy.ch", "Ch")

    def __init__(self, x) -> None:
        self.x = x

    def __reduce_ex__(self, protocol):
        import copyreg

        return copyreg._reconstructor, (type(self), object, None), {"x": self.x, "_dirty_vars": {"x"}}


class CscMatrix:
    """Plays scipy.sparse.csc.csc_matrix with Python 2 scipy's state."""

    py2_global = ("scipy.sparse.csc", "csc_matrix")

    def __init__(self, dense) -> None:
        import numpy as np
        import scipy.sparse as sp

        m = sp.csc_matrix(np.asarray(dense))
        self.state = {
            "_shape": m.shape,
            "maxprint": 50,
            "format": "csc",
            "data": m.data,
            "indices": m.indices,
            "indptr": m.indptr,
        }

    def __reduce_ex__(self, protocol):
        import copyreg

        return copyreg.__newobj__, (type(self),), self.state


def dumps_py2(obj: object) -> bytes:
    buf = io.BytesIO()
    Py2Pickler(buf).dump(obj)
    data = buf.getvalue()
    assert b"_codecs" not in data and b"builtins" not in data and b"copyreg" not in data
    return data
