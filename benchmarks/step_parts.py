"""Kernel microseconds per closed-loop step with parts of the step switched off.

``python -m benchmarks.step_parts [repeats]`` times ``closed_loop_kernel`` alone (no set-up, no
host propagation, no records) on the ``dice-shuttle-1997`` preset (4200 steps, every fan on,
jets once per step, ``accuracy = "fast"``), as the minimum over ``repeats`` calls of the calling
thread's CPU time, for the full step and for variants with a part switched off; the cost of a
part is the difference of two rows. A variant whose free-flyer leaves the cabin box stops early;
its time is divided by the steps it integrated. Not part of ``middeck bench`` (no target); the
figures are in docs/performance.md ("Flops of one run-step and the distance to peak").
"""

from __future__ import annotations

import sys
import time

VARIANTS = {
    "full step": {},
    "jets exact (ring quadrature)": {"disturbances.air_jets.accuracy": "exact"},
    "no thrust noise": {"thrusters.noise.enabled": False},
    "no jets": {"disturbances.air_jets.enabled": False},
    "no controller (valves servoed to neutral)": {"control.enabled": False},
    "no thrusters (controller still runs)": {"thrusters.enabled": False},
    "no jets, no noise": {
        "disturbances.air_jets.enabled": False,
        "thrusters.noise.enabled": False,
    },
    "no controller, no thrusters (rigid body and jets)": {
        "control.enabled": False,
        "thrusters.enabled": False,
    },
    "rigid body and host lookups only": {
        "control.enabled": False,
        "thrusters.enabled": False,
        "disturbances.air_jets.enabled": False,
    },
}


def run(repeats: int = 7) -> dict:
    import numpy as np

    import middeck
    from middeck import params
    from middeck.engine import closed_loop as cl
    from middeck.engine.host import propagate_host
    from middeck.sim.loop import initial_loop_state

    out = {}
    hs = None
    for label, overrides in VARIANTS.items():
        s = middeck.preset("dice-shuttle-1997", overrides)
        steps = s.simulation.steps
        if hs is None:  # the host does not depend on the variants
            hs, _ = propagate_host(params.host_config(s), steps, s.simulation.dt_s)
        p = params.flyer_params(s)
        act, ctl, names = params.loop_params(s)
        rec = cl.allocate_loop_records(1, len(names))
        best = np.inf
        done = steps
        for _ in range(repeats + 1):  # the first call compiles or loads the kernel
            rng = np.random.default_rng(0)
            st = initial_loop_state(act, ctl, rng)
            t0 = time.thread_time()
            cl.closed_loop_kernel(st, 0, steps, 0.1, hs, p, act, ctl, rng, 1, rec, False)
            best = min(best, time.thread_time() - t0)
            done = int(st.metrics[0]["count"])
        out[label] = {"us_per_step": best / done * 1e6, "steps": done}
        print(f"    {label:52s} {best / done * 1e6:7.3f} us/step  ({done} steps)")
    return out


if __name__ == "__main__":
    run(int(sys.argv[1]) if len(sys.argv) > 1 else 7)
