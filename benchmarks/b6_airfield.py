"""B6: the closed-loop kernel's cost per step with an air field on, against the analytic jets.

The ``iss-freeflyer`` preset, 420 s at dt = 0.1 s, everything on (twelve single nozzles with
noise, redistributing allocation, NRLMSIS), timed as the compiled closed-loop kernel alone:

* ``jets``: the analytic jets as they stand (two diffusers, the preset's jet mode: one evaluation
  per step, extrapolated to the RK4 stages);
* ``jets_stage``: the same jets evaluated at every RK4 stage;
* ``field_6``, ``field_12``: the synthetic ISS field of ``examples/make_iss_field.py`` (0.1 m,
  13 steps, looped) in replace mode (the jets and the ventilation drag are off), its drag over 6
  or 12 shell points at every RK4 stage;
* ``field_add``: the field added to the jets and the ventilation.

The target (issue 15): ``field_6`` within 2x of ``jets``. The per-call costs of the two wrenches
and the memory of a run's window of a large field are measured by :mod:`benchmarks.airfield`
and printed here too.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from .common import median_time

ROOT = Path(__file__).resolve().parents[1]
TARGET_RATIO = 2.0


def closed_loop_costs(field: str, repeats: int = 5) -> dict:
    import middeck
    from middeck import params
    from middeck.engine import closed_loop as cl
    from middeck.engine.host import propagate_host
    from middeck.sim.run import initial_loop_state

    af = "disturbances.air_field."
    on = {af + "enabled": True, af + "file": field, af + "time_mode": "loop"}
    cases = {
        "jets": {},
        "jets_stage": {"simulation.jet_update": "stage"},
        "field_6": on,
        "field_12": {**on, af + "shell_points": 12},
        "field_add": {**on, af + "combine": "add"},
    }
    out = {}
    for name, overrides in cases.items():
        s = middeck.preset("iss-freeflyer", overrides)
        steps = s.simulation.steps
        dt = s.simulation.dt_s
        hs, _ = propagate_host(params.host_config(s), steps, dt)
        p = params.flyer_params(s, steps * dt)
        act, ctl, names = params.loop_params(s)
        rec = cl.allocate_loop_records(steps + 1, len(names))

        def kernel(p=p, act=act, ctl=ctl, hs=hs, rec=rec, steps=steps, dt=dt):
            rng = np.random.default_rng(0)
            st = initial_loop_state(act, ctl, rng)
            cl.closed_loop_kernel(st, 0, steps, dt, hs, p, act, ctl, rng, 1, rec)
            return st

        k, _ = median_time(kernel, repeats)
        st = kernel()
        out[name] = {
            "kernel_s": k,
            "kernel_us_per_step": k / steps * 1e6,
            "steps": steps,
            "status": int(st.fault[0]),
            "jets": int(p.jet_origin_C.shape[0]),
            "shell_points": int(p.air_field.shell_D.shape[0]),
        }
    out["ratio_field_6_to_jets"] = (
        out["field_6"]["kernel_us_per_step"] / out["jets"]["kernel_us_per_step"]
    )
    out["ratio_field_12_to_jets"] = (
        out["field_12"]["kernel_us_per_step"] / out["jets"]["kernel_us_per_step"]
    )
    out["target_ratio"] = TARGET_RATIO
    out["within_target"] = out["ratio_field_6_to_jets"] <= TARGET_RATIO
    return out


def run(quick: bool = False, repeats: int = 5) -> dict:
    sys.path.insert(0, str(ROOT / "examples"))
    import make_iss_field

    from . import airfield

    with tempfile.TemporaryDirectory() as tmp:
        field = f"{tmp}/iss.nc"
        make_iss_field.main(["--out", field, "--spacing", "0.1"])
        out = {"closed_loop": closed_loop_costs(field, 3 if quick else repeats)}
    out["wrench_per_call"] = airfield.kernel_cost(20_000 if quick else 200_000)
    out["memory"] = airfield.memory(50, 20) if quick else airfield.memory()
    c = out["closed_loop"]
    print("B6  air field in the closed loop: iss-freeflyer, 420 s at 0.1 s (4200 steps)")
    labels = {
        "jets": "analytic jets (as they stand)  ",
        "jets_stage": "analytic jets at every stage   ",
        "field_6": "air field, 6 points, replace   ",
        "field_12": "air field, 12 points, replace  ",
        "field_add": "air field, 6 points, add, jets",
    }
    for name, label in labels.items():
        r = c[name]
        us, sec = r["kernel_us_per_step"], r["kernel_s"]
        print(f"    {label}  kernel {us:6.2f} us/step  ({sec:.3f} s)")
    print(
        f"    field / jets: {c['ratio_field_6_to_jets']:.2f}x (6 points), "
        f"{c['ratio_field_12_to_jets']:.2f}x (12 points); target <= {TARGET_RATIO:g}x: "
        f"{'met' if c['within_target'] else 'NOT met'}"
    )
    w = out["wrench_per_call"]
    print(
        f"    per call: air field {w['air_field_6_points_ns']:.0f} ns (6 points), "
        f"{w['air_field_12_points_ns']:.0f} ns (12); jets {w['air_jets_2_diffusers_ns']:.0f} ns"
    )
    m = out["memory"]
    print(
        f"    window of a {m['field_nodes']:.0e}-node, {m['field_steps']}-step field "
        f"({m['field_float64_MB']:.0f} MB in float64): loaded {m['loaded_MB']:.1f} MB in "
        f"{m['load_s']:.2f} s; Python-side peak {m['tracemalloc_peak_MB']:.0f} MB (tracemalloc), "
        f"peak RSS +{m['rss_growth_MB']:.0f} MB"
    )
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), indent=2))
