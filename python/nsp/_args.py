"""Checks of the arguments every nsp call shares: paths and node values.

The Rust core (``nsp._nsp``) calls :func:`fspath` too, so a path given to
``nsp.Model.load`` or ``nsp._nsp.sweep_merge`` is checked as one given to
the Python layer.
"""

from .errors import ModelError


def fspath(name, value):
    """``value`` as a path string, by ``os.fspath`` semantics.

    Accepts a ``str`` or an ``os.PathLike`` whose ``__fspath__`` returns a
    ``str``; raises ``TypeError`` naming ``name`` for anything else (``None``,
    numbers, bytes paths), and ``nsp.ModelError`` (a ``ValueError``) for an
    empty path (it would name the current directory) or one holding a NUL
    character.
    """
    if isinstance(value, str):
        path = value
    elif hasattr(type(value), "__fspath__") and not isinstance(value, (bytes, bytearray)):
        path = type(value).__fspath__(value)
        if not isinstance(path, str):
            raise TypeError(
                f"{name}: {type(value).__name__}.__fspath__() returned {type(path).__name__}; "
                "nsp takes str paths only"
            )
    elif isinstance(value, (bytes, bytearray, memoryview)):
        raise TypeError(f"{name} must be a str or os.PathLike path; bytes paths are not supported (decode it first)")
    else:
        raise TypeError(f"{name} must be a str or os.PathLike path (got {type(value).__name__})")
    if path == "":
        raise ModelError(f"{name} is an empty path; name a file or directory ('.' for the current one)", name)
    if "\0" in path:
        raise ModelError(f"{name} holds a NUL character: {path!r}", name)
    return path


def node_values(values):
    """``values`` for ``Simulation.set_output`` as a C-ordered float32 array.

    Takes a NumPy array or nested list of real numbers (integer or
    floating dtype). Raises ``TypeError`` for ``None``, masked arrays,
    booleans, complex numbers, structured, object and string arrays; the
    shape is checked against the area by the core.
    """
    import numpy as np

    if values is None:
        raise TypeError("values must be an array of numbers (got None)")
    if isinstance(values, np.ma.MaskedArray):
        raise TypeError(
            "values is a masked array; nsp does not honour masks: give values.filled(x) "
            "or a plain array"
        )
    if isinstance(values, (str, bytes, bytearray, dict, set)):
        raise TypeError(f"values must be an array of numbers (got {type(values).__name__})")
    try:
        arr = np.asarray(values)
    except (ValueError, TypeError) as e:
        raise TypeError(f"values must be an array of numbers: {e}") from None
    if arr.dtype.kind not in "iuf":
        what = {
            "b": "booleans (use values.astype(np.float32) for 0 and 1)",
            "c": "complex numbers",
            "V": "a structured or void dtype",
            "O": "Python objects",
            "U": "strings",
            "S": "bytes",
            "M": "datetimes",
            "m": "timedeltas",
        }.get(arr.dtype.kind, f"dtype {arr.dtype}")
        raise TypeError(f"values must be integers or floating-point numbers (got {what}, dtype {arr.dtype})")
    if arr.dtype.kind == "f" and arr.dtype.itemsize > 4:
        big = np.finfo(np.float32).max
        finite = arr[np.isfinite(arr)]
        if finite.size and np.abs(finite).max() > big:
            worst = finite.flat[np.abs(finite).argmax()]
            raise ModelError(f"values must fit in float32 (got {worst!r}, beyond +-{big:.4g})", "values")
    # np.asarray keeps a 0-d array 0-d (np.ascontiguousarray would make it
    # 1-d, and a scalar would pass for a one-node area).
    return np.asarray(arr, dtype=np.float32, order="C")
