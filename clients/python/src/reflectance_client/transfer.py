"""Which format carries an answer or a request body: ``.npy`` unless JSON is smaller.

The decision is made before the request, from the number of values the answer will hold, so
it compares estimates of both sizes. Both kinds of answer carry the same ``X-*`` headers; beyond
them a ``.npy`` answer adds its 128-byte header and a ``Content-Disposition`` (about 180 bytes)
and a JSON answer its metadata body (about 300 bytes for ``/v1/evaluate``, more for the tables),
and a JSON number costs more bytes than its binary form. Measured against the server for
one-value answers (headers + body): evaluate 567 bytes as ``.npy`` against 694 as JSON, albedo
1254 against 1927, lut 1705 against 2547. So ``auto`` picks ``.npy`` for every table the server
makes today; the comparison stays so that a leaner JSON answer would be used where it wins.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

#: The dtypes the server writes, by every spelling it accepts, to NumPy's names.
DTYPE_NAMES = {
    "float32": "float32",
    "<f4": "float32",
    "f32": "float32",
    "float64": "float64",
    "<f8": "float64",
    "f64": "float64",
    "float16": "float16",
    "<f2": "float16",
    "f16": "float16",
}

# Bytes of an answer beyond the headers both formats share and beyond its values (measured on
# /v1/evaluate, the leanest JSON answer), and the typical bytes of one JSON number with its comma
# (shortest round-trip decimal of a value rounded to the dtype, e.g. 0.15915494309189535).
NPY_OVERHEAD = 180
JSON_OVERHEAD = 300
JSON_BYTES_PER_VALUE = {"float64": 19.0, "float32": 11.0, "float16": 7.0}

TRANSFERS = ("auto", "npy", "json")


def dtype_name(dtype: Any) -> Optional[str]:
    """NumPy's name for a dtype given as a server spelling or anything ``np.dtype`` takes."""
    if dtype is None:
        return None
    if isinstance(dtype, str) and dtype in DTYPE_NAMES:
        return DTYPE_NAMES[dtype]
    name: str = np.dtype(dtype).name
    if name not in ("float16", "float32", "float64"):
        raise ValueError(f"the server writes float16, float32 or float64, not {name}")
    return name


def json_is_smaller(n_values: int, dtype: str) -> bool:
    """Whether a JSON answer of ``n_values`` numbers in ``dtype`` is expected to be smaller."""
    npy = NPY_OVERHEAD + n_values * np.dtype(dtype).itemsize
    js = JSON_OVERHEAD + n_values * JSON_BYTES_PER_VALUE[dtype]
    return js < npy


def choose(transfer: str, n_values: int, dtype: str) -> str:
    """``"npy"`` or ``"json"`` for a requested ``transfer`` (``auto``, ``npy``, ``json``)."""
    if transfer not in TRANSFERS:
        raise ValueError(f"transfer is one of {TRANSFERS}, got {transfer!r}")
    if transfer != "auto":
        return transfer
    return "json" if json_is_smaller(n_values, dtype) else "npy"
