"""Where the milliseconds of one B2 run go: ``python -m benchmarks.b2_breakdown [calls]``.

Wraps the pieces of ``middeck.simulate`` (set-up, host propagation, the closed-loop kernel, the
records, the summary, the Dataset) with ``time.thread_time()`` for the duration of the
measurement, runs the dice-shuttle-1997 preset (420 s at 0.1 s) ``calls`` times with the set-up
caches cleared before each call (a first call) and then as repeats, and prints the median CPU
time of each piece; the rest of the call is "other Python". Thread CPU time, not wall time: on a
shared machine it is the less disturbed figure. Not part of ``middeck bench`` (no target).
"""

from __future__ import annotations

import statistics
import sys
import time
from collections import defaultdict


def run(calls: int = 11) -> dict:
    import middeck
    from middeck import params
    from middeck.engine import closed_loop as cl
    from middeck.engine import host
    from middeck.sim import batch, results
    from middeck.sim import requirements as rq
    from middeck.sim import run as run_mod
    from middeck.sim import setup_cache as sc

    clk = time.thread_time
    acc: dict = defaultdict(float)
    saved = []

    def wrap(mod, name, label):
        f = getattr(mod, name)
        saved.append((mod, name, f))

        def timed(*a, **k):
            t0 = clk()
            try:
                return f(*a, **k)
            finally:
                acc[label] += clk() - t0

        setattr(mod, name, timed)

    static = "summary: static (authority, runaway, speed limit)"
    pieces = [
        (host, "environment", "host: environment tables"),
        (host, "host_kernel", "host: compiled RK4 kernel"),
        (host, "_dcm_BO_from", "host: dcm_BO (numpy einsum)"),
        (cl, "closed_loop_kernel", "closed-loop kernel (with dispatch)"),
        (params, "host_config", "set-up: host configuration"),
        (params, "loop_params", "set-up: loop parameters"),
        (params, "flyer_params", "set-up: free-flyer parameters"),
        (params, "axis_authority", static),
        (rq, "runaway", static),
        (rq, "speed_limit", static),
        (batch, "_collect", "records: _collect"),
        (batch, "run_summary", "summary: run_summary"),
        (batch, "initial_loop_state", "set-up: initial loop state"),
        (run_mod, "run_dataset", "Dataset: run_dataset (xarray, provenance)"),
    ]
    s = middeck.preset("dice-shuttle-1997")
    middeck.simulate(s)  # compile or load the kernels
    out = {}
    for mod, name, label in pieces:
        wrap(mod, name, label)
    try:
        for first in (True, False):
            rows = []
            for _ in range(calls):
                if first:
                    sc.clear_caches()
                    results.clear_toml_cache()
                acc.clear()
                t0 = clk()
                middeck.simulate(s)
                rows.append((clk() - t0, dict(acc)))
            total = statistics.median(r[0] for r in rows)
            labels = sorted({k for r in rows for k in r[1]})
            parts = {lab: statistics.median(r[1].get(lab, 0.0) for r in rows) for lab in labels}
            parts["other Python"] = total - sum(parts.values())
            out["first" if first else "repeat"] = {"total_s": total, "parts_s": parts}
    finally:
        for mod, name, f in saved:
            setattr(mod, name, f)
    for kind, r in out.items():
        print(f"B2 {kind} call: {r['total_s'] * 1e3:.1f} ms thread CPU (median of {calls})")
        for lab, v in r["parts_s"].items():
            print(f"    {lab:50s} {v * 1e3:7.2f} ms")
    return out


if __name__ == "__main__":
    run(int(sys.argv[1]) if len(sys.argv) > 1 else 11)
