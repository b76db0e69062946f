"""What a right-hand side of the free-flyer costs with and without its call boundaries.

``python -m benchmarks.rhs_calls`` times a compiled loop of 100 000 ``flyer_rhs`` evaluations at
the ``dice-shuttle-1997`` host's half steps (no jets) three ways: as compiled (``flyer_rhs`` is
inlined, but it calls ``flyer_loads``, which calls ``air_field_wrench_kernel``, both taking the
``hs`` and ``p`` NamedTuples), with the same ``flyer_loads`` source compiled inline into the
loop, and with the air-field kernel inlined too. The inlined copies are made in this process
from the functions' ``py_func`` (nothing in the package changes). The difference is the cost of
the two calls: numba's reference counting of every array the tuples carry. Thread CPU time,
minimum of 7. Figures in docs/performance.md ("What bounds the kernel: not the flops").
"""

from __future__ import annotations

import time


def run(n: int = 100_000, repeats: int = 7) -> dict:
    import numba as nb
    import numpy as np

    import middeck
    from middeck import params
    from middeck.core import airfield
    from middeck.core.sources import N_SOURCES
    from middeck.engine import flyer
    from middeck.engine.host import propagate_host

    s = middeck.preset("dice-shuttle-1997", {"disturbances.air_jets.enabled": False})
    hs, _ = propagate_host(params.host_config(s), 4200, 0.1)
    p = params.flyer_params(s)
    sf = np.empty((N_SOURCES, 3))
    st = np.empty((N_SOURCES, 3))

    def make(loads):
        @nb.njit
        def loop(n, hs, p, sf, st):
            acc = 0.0
            q = (0.0, 0.0, 0.0, 1.0)
            z = (0.0, 0.0, 0.0)
            for i in range(n):
                v = (1e-3 * i, 0.0, 0.0)
                _, dv, _, t = loads(z, v, q, z, i % 8000, hs, p, z, z, z, z, sf, st, 0.1 * i)
                acc += dv[0] + t[0]
            return acc

        return loop

    def best(loop):
        loop(10, hs, p, sf, st)
        out = np.inf
        for _ in range(repeats):
            t0 = time.thread_time()
            loop(n, hs, p, sf, st)
            out = min(out, time.thread_time() - t0)
        return out / n * 1e9

    res = {"as compiled": best(make(flyer.flyer_loads))}
    inline = nb.njit(inline="always", error_model="numpy")
    res["flyer_loads inlined"] = best(make(inline(flyer.flyer_loads.py_func)))
    saved = flyer.air_field_wrench_kernel
    flyer.air_field_wrench_kernel = nb.njit(inline="always")(
        airfield.air_field_wrench_kernel.py_func
    )
    try:
        res["flyer_loads and the air-field kernel inlined"] = best(
            make(inline(flyer.flyer_loads.py_func))
        )
    finally:
        flyer.air_field_wrench_kernel = saved
    for label, ns in res.items():
        print(f"    {label:48s} {ns:6.0f} ns per right-hand side")
    return res


if __name__ == "__main__":
    run()
