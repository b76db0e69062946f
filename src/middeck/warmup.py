"""Compile the kernels ahead (``middeck warmup``), and tell whether that is still to do.

numba compiles the integrators the first time they run (one to two minutes on two cores) and keeps
them in its on-disk cache (``cache=True``), so only the first run after an install, or after the
source changed, waits. :func:`warmup` runs a few seconds of a survey and of a closed-loop run of
each built-in free-flyer kind, which compiles and caches every kernel those commands use.
"""

from __future__ import annotations

import time

COMPILING_NOTE = (
    "compiling the kernels (first run only, one to two minutes; `middeck warmup` does it ahead)"
)


def _kernels():
    from .engine import closed_loop, flyer, host

    return (host.host_kernel, flyer.drift_kernel, closed_loop.closed_loop_kernel)


def compiled_ahead() -> bool:
    """True when numba's on-disk cache holds a current build of every main kernel.

    A kernel whose source changed since it was cached counts as not compiled. Any doubt (an
    unreadable cache, a numba without this cache layout) answers False.
    """
    try:
        for k in _kernels():
            if k.signatures:
                continue  # compiled in this process already
            index = k._cache._cache_file._load_index()
            if not index:
                return False
        return True
    except Exception:  # noqa: BLE001 - internal numba layout; doubt means "not compiled"
        return False


WARMUP_CASES = ("dice-shuttle-1997", "iss-freeflyer")
"""Presets whose short runs compile every kernel (T-nozzles and single nozzles)."""


def warmup_case(name: str, kind: str | None = None) -> None:
    """Compile the kernels of one warm-up case: a short survey and/or closed-loop run."""
    from .scenario import preset
    from .sim.run import simulate
    from .sim.survey import survey

    s = preset(name)
    if kind in (None, "survey"):
        survey(s, duration_s=10 * s.survey.dt_s)
    if kind in (None, "closed loop"):
        simulate(s, duration_s=20 * s.simulation.dt_s * s.simulation.record_every)


def warmup(progress=None, every_s: float = 15.0) -> float:
    """Run each warm-up case briefly (compiling and caching the kernels); returns [s] taken.

    ``progress`` (or None) is called with a line as each of the four steps starts and ends, and
    every ``every_s`` seconds while one compiles (a step may take a minute with nothing else to
    show).
    """
    import threading

    t0 = time.perf_counter()
    steps = [(name, kind) for name in WARMUP_CASES for kind in ("survey", "closed loop")]
    current = [""]
    done = threading.Event()

    def heartbeat():
        while not done.wait(every_s):
            progress(f"  ... still compiling {current[0]} ({time.perf_counter() - t0:.0f} s)")

    ticker = threading.Thread(target=heartbeat, daemon=True) if progress else None
    if ticker:
        ticker.start()
    try:
        for n, (name, kind) in enumerate(steps, 1):
            current[0] = f"the {kind} of {name}"
            t1 = time.perf_counter()
            warmup_case(name, kind)
            if progress:
                progress(f"  {n}/{len(steps)} {kind} of {name}: {time.perf_counter() - t1:.0f} s")
    finally:
        done.set()
        if ticker:
            ticker.join()
    return time.perf_counter() - t0
