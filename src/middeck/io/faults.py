"""Fault injection for the crash-safety tests: stop or kill this process at a named point.

The environment variable ``MIDDECK_FAULT`` names one point, optionally its occurrence and the
action, as ``POINT[:N][=ACTION]``: ``write:3`` kills the process (SIGKILL, as a crash would) at
the third atomic file write, just before that file is renamed into place; ``commit=stop`` stops it
(SIGSTOP) just before an output folder is moved into place, so a test can try a second writer
while the first holds the lock. Points:

``write``
    an atomic file write, after the temporary is complete and before its rename
    (:func:`middeck.io.atomic.atomic_path`).
``locked``
    an output folder's lock has just been taken (:class:`middeck.io.outdir.OutputFolder`).
``commit``
    an output folder is complete and about to be moved into place.
``swapped``
    a replaced output folder has just been swapped with its successor and is about to be deleted.
``block``
    a sweep block has just been written to the store (:func:`middeck.sweep.runner.run_sweep`).
``task``
    a Dask worker starts a block of runs (a sweep's or ``verify``'s): a worker that dies there
    stands for one that crashes.

Without the variable every call is a dictionary look-up and nothing else. A test that kills at a
named point is deterministic: the state it then inspects does not depend on the machine's speed.
"""

from __future__ import annotations

import os
import signal

_COUNTS: dict[str, int] = {}


def _spec() -> tuple[str, int, str] | None:
    raw = os.environ.get("MIDDECK_FAULT", "")
    if not raw:
        return None
    point, _, action = raw.partition("=")
    name, _, count = point.partition(":")
    return name, int(count or 1), action or "kill"


def point(name: str) -> None:
    """Stop or kill this process here if ``MIDDECK_FAULT`` names this point and occurrence."""
    spec = _spec()
    if spec is None or spec[0] != name:
        return
    _COUNTS[name] = _COUNTS.get(name, 0) + 1
    if _COUNTS[name] != spec[1]:
        return
    if spec[2] == "stop":
        os.kill(os.getpid(), signal.SIGSTOP)
    elif spec[2] == "killgroup":
        os.killpg(os.getpgrp(), signal.SIGKILL)
    else:
        os.kill(os.getpid(), signal.SIGKILL)
