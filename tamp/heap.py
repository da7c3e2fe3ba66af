"""The garbage collector around a planning call: what lived before it stays out of its scans."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator


@contextlib.contextmanager
def settled_heap() -> Iterator[None]:
    """Leave every object alive so far out of the collector's scans until the block ends (garbage
    among them waits for the first collection after it; a collection first would cost more than it
    saves). A search allocates nodes by the hundred thousand, and every full collection they
    trigger would otherwise walk all that lived before it again (the caches of earlier plans, the
    scene, the robot model): a sixth of a small search's time in a long-lived process. Plans do not
    change. The setting is the process's, so only its edges use it: the command line, the
    benchmark's trials and the planning services."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
