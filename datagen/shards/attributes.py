"""HDF5 attribute I/O for shards.

Strings are stored as *fixed-length* UTF-8 so they live inside the object header, which
the 'latest' file format checksums. Variable-length strings would go to the global
heap, which has no checksum: a flipped byte there can send HDF5 into an endless loop.
"""

from __future__ import annotations

import h5py
import numpy as np


def write_attr(obj: h5py.HLObject, name: str, value) -> None:
    """Set one attribute: str as fixed-length UTF-8, ints as int64, floats as float64."""
    if isinstance(value, str):
        encoded = value.encode("utf-8")
        obj.attrs.create(name, np.array(encoded), dtype=h5py.string_dtype("utf-8", max(len(encoded), 1)))
    elif isinstance(value, (bool, np.bool_)):
        raise TypeError(f"attribute {name!r}: store booleans as strings or ints")
    elif isinstance(value, (int, np.integer)):
        obj.attrs.create(name, np.int64(value))
    elif isinstance(value, (float, np.floating)):
        obj.attrs.create(name, np.float64(value))
    else:
        raise TypeError(f"attribute {name!r}: unsupported type {type(value).__name__}")


def read_attrs(obj: h5py.HLObject) -> dict:
    """All attributes of ``obj`` as Python str / int / float values."""
    out = {}
    for name, value in obj.attrs.items():
        if isinstance(value, (bytes, np.bytes_)):
            value = value.decode("utf-8", errors="replace")
        elif isinstance(value, np.integer):
            value = int(value)
        elif isinstance(value, np.floating):
            value = float(value)
        out[name] = value
    return out
