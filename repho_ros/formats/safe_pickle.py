"""Loading joblib / pickle files without running the code they name.

A pickle may ask the loader to call any importable function (``os.system`` included). VisTracker
results are pickles that users take from other people's result folders, so they are read with an
unpickler that resolves only: numpy arrays, dtypes and scalars, joblib's array wrapper, and plain
containers (dict, list, tuple, set, str, bytes, numbers). Any other class or function is refused with
one line naming the file and the class; nothing of the file is executed.
"""

from __future__ import annotations

import os
from pathlib import Path

from joblib.numpy_pickle import NumpyUnpickler
from joblib.numpy_pickle_utils import _validate_fileobject_and_memmap

from repho_ros.errors import InputError

#: (module, name) pairs a VisTracker / joblib pickle may name.
ALLOWED_GLOBALS = frozenset(
    [(m, n) for m in ("numpy.core.multiarray", "numpy._core.multiarray") for n in ("_reconstruct", "scalar")]
    + [(m, "_frombuffer") for m in ("numpy.core.numeric", "numpy._core.numeric")]
    + [
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.dtypes", "StrDType"),
        ("numpy.dtypes", "BytesDType"),
        ("numpy.dtypes", "Float32DType"),
        ("numpy.dtypes", "Float64DType"),
        ("numpy.dtypes", "Int64DType"),
        ("numpy.dtypes", "Int32DType"),
        ("numpy.dtypes", "BoolDType"),
        ("numpy.dtypes", "ObjectDType"),
        ("joblib.numpy_pickle", "NumpyArrayWrapper"),
        ("collections", "OrderedDict"),
        ("_codecs", "encode"),
    ]
    + [
        ("builtins", n)
        for n in (
            "dict",
            "list",
            "tuple",
            "set",
            "frozenset",
            "str",
            "bytes",
            "bytearray",
            "int",
            "float",
            "complex",
            "bool",
            "slice",
        )
    ]
)


class UnsafePickleError(InputError):
    """The pickle names a class or function outside :data:`ALLOWED_GLOBALS`."""


class RestrictedUnpickler(NumpyUnpickler):
    """joblib's unpickler (arrays stored after the pickle stream, compressed files) with ``find_class``
    limited to :data:`ALLOWED_GLOBALS`."""

    def find_class(self, module: str, name: str):
        if (module, name) not in ALLOWED_GLOBALS:
            raise UnsafePickleError(
                self.filename,
                f"refusing to load: the pickle asks for {module}.{name}, which is "
                "not an array, dtype or plain container (loading it could run code)",
            )
        return super().find_class(module, name)


def safe_load(path: str | os.PathLike):
    """``joblib.load(path)`` through :class:`RestrictedUnpickler`.

    Raises:
        UnsafePickleError: the file names anything else (nothing was executed).
        Other exceptions of a truncated or corrupt file propagate (the caller words them).
    """
    path = Path(path)
    with open(path, "rb") as f:
        with _validate_fileobject_and_memmap(f, str(path), None) as (fobj, _):
            if isinstance(fobj, str):  # a pre-0.10 joblib file with companion .npy files: never followed
                raise UnsafePickleError(path, "refusing to load: an old joblib format that reads companion files")
            return RestrictedUnpickler(str(path), fobj, ensure_native_byte_order=True).load()
