"""The official SMPL model files, read without chumpy.

SMPL's ``.pkl`` files as distributed were written by Python 2: a protocol-2 pickle of a
dict whose arrays are ``chumpy.ch.Ch`` objects (the array in their state's ``x``, beside
a ``set`` of dirty variables) and whose joint regressor is a ``scipy.sparse.csc_matrix``.
``smplx`` needs the unmaintained ``chumpy`` package to unpickle them. Here a restricted
unpickler of their own resolves exactly the globals written out in ``_ALLOWED`` (each to
a stand-in that only records state) and turns the stand-ins into numpy / scipy objects
afterwards: no other callable can run while the file loads. The ``.npz`` form (arrays
only) loads with numpy, without pickle.

File names, any case: ``basicmodel_{f,m,neutral}_lbs_10_207_0_v<version>.pkl`` (the
download) or ``SMPL_{FEMALE,MALE,NEUTRAL}.{pkl,npz}`` (smplx's names).
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

GENDERS = ("neutral", "male", "female")
_SHORT = {"neutral": "neutral", "male": "m", "female": "f"}
_OFFICIAL = re.compile(r"^basicmodel_(f|m|neutral)_lbs_10_207_0_v\d+(\.\d+)*\.pkl$")
_SMPLX_NAME = re.compile(r"^smpl_(neutral|male|female)\.(pkl|npz)$")
# The arrays smplx reads, and their shapes' tails (V = vertices, J = 24 joints).
REQUIRED = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f")


class SmplFileError(ValueError):
    """A missing or malformed SMPL model file; the message names the folder or file."""


class _Ch:
    """chumpy.ch.Ch as it lies in the file: its state holds the array in ``x``."""

    def __setstate__(self, state: dict) -> None:
        self.state = state


class _Sparse:
    """A scipy sparse matrix as Python 2 pickled it: its __dict__ (data, indices, indptr, _shape)."""

    format = "csc"

    def __setstate__(self, state: dict) -> None:
        self.state = state


class _Csr(_Sparse):
    format = "csr"


def _reconstructor(cls: type, base: type, state: object) -> object:
    """copy_reg._reconstructor, for the stand-ins only (Python 2's protocol for new-style
    objects pickled without __reduce_ex__)."""
    if cls not in (_Ch, _Sparse, _Csr) or base is not object or state is not None:
        raise pickle.UnpicklingError(f"copy_reg._reconstructor called for {cls!r}, which is not a SMPL array")
    return object.__new__(cls)


_NUMPY = {(m, n) for m in ("numpy.core.multiarray", "numpy._core.multiarray") for n in ("_reconstruct", "scalar")}
_ALLOWED: dict[tuple[str, str], Any] = {
    **{key: None for key in _NUMPY},  # resolved by numpy itself
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("chumpy.ch", "Ch"): _Ch,
    ("scipy.sparse.csc", "csc_matrix"): _Sparse,
    ("scipy.sparse._csc", "csc_matrix"): _Sparse,
    ("scipy.sparse.csr", "csr_matrix"): _Csr,
    ("scipy.sparse._csr", "csr_matrix"): _Csr,
    ("copy_reg", "_reconstructor"): _reconstructor,
    ("copyreg", "_reconstructor"): _reconstructor,
    ("__builtin__", "object"): object,
    ("builtins", "object"): object,
    ("__builtin__", "set"): set,
    ("builtins", "set"): set,
    ("_codecs", "encode"): None,  # Python 3 protocol-2 pickles of bytes
}


class _SmplUnpickler(pickle.Unpickler):
    def __init__(self, fh: Any, source: Path) -> None:
        super().__init__(fh, encoding="latin1")
        self.source = source

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in _ALLOWED:
            raise SmplFileError(
                f"{self.source}: refused to load global '{module}.{name}'; a SMPL model file holds only "
                "arrays (numpy, chumpy.ch.Ch, scipy sparse) and strings"
            )
        target = _ALLOWED[(module, name)]
        if target is None:
            target = super().find_class(module, name)
        return target


def _plain(value: Any, source: Path, key: str) -> Any:
    """Stand-ins -> numpy arrays / scipy matrices."""
    if isinstance(value, _Ch):
        x = value.state.get("x") if isinstance(value.state, dict) else None
        if not isinstance(x, np.ndarray):
            raise SmplFileError(f"{source}: '{key}' is a chumpy array without its values ('x')")
        return x
    if isinstance(value, _Sparse):
        s = value.state
        try:
            cls = sp.csc_matrix if value.format == "csc" else sp.csr_matrix
            return cls((s["data"], s["indices"], s["indptr"]), shape=tuple(s["_shape"]))
        except (KeyError, TypeError, ValueError) as err:
            raise SmplFileError(f"{source}: '{key}' is not a readable sparse matrix ({err})") from None
    return value


def load_smpl_file(path: Path) -> dict[str, Any]:
    """The model's arrays by name (the keys smplx reads), from a .pkl or .npz."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as npz:
                data: dict[str, Any] = {k: npz[k] for k in npz.files}
        else:
            with open(path, "rb") as fh:
                data = _SmplUnpickler(fh, path).load()
    except SmplFileError:
        raise
    except (OSError, EOFError, ValueError, pickle.UnpicklingError, AttributeError, TypeError) as err:
        raise SmplFileError(f"{path}: not a readable SMPL model file ({type(err).__name__}: {err})") from None
    if not isinstance(data, dict):
        raise SmplFileError(f"{path}: a SMPL model file holds a dict of arrays, found {type(data).__name__}")
    data = {k: _plain(v, path, k) for k, v in data.items()}
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise SmplFileError(f"{path}: not a SMPL model file (missing {', '.join(missing)})")
    V = np.shape(data["v_template"])[0]
    for key, shape in (("v_template", (V, 3)), ("weights", (V, 24)), ("J_regressor", (24, V))):
        if tuple(np.shape(data[key])) != shape:
            raise SmplFileError(f"{path}: '{key}' has shape {np.shape(data[key])}, expected {shape}")
    return data


def find_smpl_file(folder: Path, gender: str) -> Path:
    """The folder's model file for ``gender`` (neutral, male, female), by either naming."""
    folder = Path(folder)
    if gender not in GENDERS:
        raise ValueError(f"gender {gender!r}: allowed {', '.join(GENDERS)}")
    for p in sorted(folder.iterdir()) if folder.is_dir() else []:
        name = p.name.lower()
        m, n = _SMPLX_NAME.match(name), _OFFICIAL.match(name)
        if (m and m.group(1) == gender) or (n and n.group(1) == _SHORT[gender]):
            return p
    raise SmplFileError(
        f"{folder}: no SMPL {gender} model file (looked for SMPL_{gender.upper()}.pkl / .npz and "
        f"basicmodel_{_SHORT[gender]}_lbs_10_207_0_v*.pkl, any case)"
    )
