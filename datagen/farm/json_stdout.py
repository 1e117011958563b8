"""Stdout kept for the one JSON document a ``--json`` command promises.

Libraries print to the process's stdout on their own (Ray's raylet notices when a worker
dies, Blender's log); while the command works, file descriptor 1 points at stderr, and the
JSON goes to the real stdout through the stream this yields.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO


@contextmanager
def stdout_reserved_for_json() -> Iterator[TextIO]:
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    real_stdout = os.fdopen(saved, "w")
    try:
        yield real_stdout
    finally:
        sys.stdout.flush()
        real_stdout.flush()
        os.dup2(saved, 1)
        real_stdout.close()
