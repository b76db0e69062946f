"""B2: one closed-loop run of the full dice-shuttle-1997 preset, 420 s at dt = 0.1 s.

Everything is on: all disturbances, six thrusters with noise, the controller. Timed: the whole
``middeck.simulate`` call (set-up, host propagation, the kernel and the Dataset), and the
compiled kernel alone. ``simulate`` keeps a scenario's seed-independent set-up (and a short
run's host propagation) between calls, so the whole call is timed twice: the first call for a
scenario (``first_wall_s``, the caches cleared before each repeat), which the target judges,
and a repeat call (``wall_s``: another seed or step of a scenario already run). Both jet
evaluation modes are reported: once per step with extrapolation (the default,
``simulation.jet_update = "step"``) and at every RK4 stage (``"stage"``). The ``iss-freeflyer``
preset (12 single nozzles, redistributing allocation with its least-squares fallback, NRLMSIS)
is timed the same way, with its default jet mode. So is DICE with the reaction wheels of
``examples/dice-wheels.toml`` (three wheels, the experiment profile, proportional dumping) over
the preset's own 420 s, beside its peer in the same run: the same preset without wheels (the
``step`` case); ``wheels_over_dice_kernel`` is their per-step kernel ratio.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import min_time as median_time

WHEELS = Path(__file__).resolve().parents[1] / "examples" / "dice-wheels.toml"


def run(repeats: int = 5) -> dict:
    import middeck
    from middeck import params
    from middeck.engine import closed_loop as cl
    from middeck.engine.host import propagate_host
    from middeck.sim import results
    from middeck.sim.batch import clear_caches
    from middeck.sim.run import initial_loop_state

    out = {"target_s": 0.03, "target_iss_over_dice": 2.0}
    cases = {
        "step": ("dice-shuttle-1997", "step"),
        "stage": ("dice-shuttle-1997", "stage"),
        "iss": ("iss-freeflyer", "step"),
        "wheels": (WHEELS, "step"),
    }
    for mode, (preset, jets) in cases.items():
        if isinstance(preset, Path):  # the wheels over the preset's duration: peer = "step"
            peer = middeck.preset("dice-shuttle-1997").simulation
            over = {"simulation.duration_s": peer.duration_s, "simulation.dt_s": peer.dt_s}
            s = middeck.load_scenario(preset, {**over, "simulation.jet_update": jets})
        else:
            s = middeck.preset(preset, {"simulation.jet_update": jets})
        steps = s.simulation.steps
        wall, _ = median_time(lambda s=s: middeck.simulate(s), repeats)

        def first(s=s):
            clear_caches()
            results.clear_toml_cache()
            middeck.simulate(s)

        first_wall, _ = median_time(first, repeats)
        hs, _ = propagate_host(params.host_config(s), steps, s.simulation.dt_s)
        p = params.flyer_params(s)
        act, ctl, names = params.loop_params(s)
        rec = cl.allocate_loop_records(steps + 1, len(names), ctl.wheels.spin_inertia.size)

        def kernel(p=p, act=act, ctl=ctl, hs=hs, rec=rec, steps=steps):
            rng = np.random.default_rng(0)
            st = initial_loop_state(act, ctl, rng)
            cl.closed_loop_kernel(st, 0, steps, 0.1, hs, p, act, ctl, rng, 1, rec)

        k, _ = median_time(kernel, repeats)
        out[mode] = {
            "wall_s": wall,
            "first_wall_s": first_wall,
            "us_per_step": wall / steps * 1e6,
            "kernel_s": k,
            "kernel_us_per_step": k / steps * 1e6,
            "real_time_factor": 420.0 / wall,
            "steps": steps,
        }
    print("B2  single closed-loop run, 420 s at 0.1 s (4200 steps)")
    for mode, label in (
        ("step", "DICE, jets per step "),
        ("stage", "DICE, jets per stage"),
        ("iss", "iss-freeflyer       "),
        ("wheels", "DICE + 3 wheels     "),
    ):
        r = out[mode]
        print(
            f"    {label}  simulate() first {r['first_wall_s'] * 1e3:6.1f} ms, "
            f"repeat {r['wall_s'] * 1e3:6.1f} ms ({r['real_time_factor']:6.0f}x real time); "
            f"kernel {r['kernel_us_per_step']:6.1f} us/step   target < 30 ms"
        )
    out["iss_over_dice_kernel"] = out["iss"]["kernel_s"] / out["step"]["kernel_s"]
    print(f"    ISS kernel / DICE kernel per step: {out['iss_over_dice_kernel']:.2f}   target <= 2")
    out["wheels_over_dice_kernel"] = out["wheels"]["kernel_s"] / out["step"]["kernel_s"]
    out["wheels_over_dice_wall"] = out["wheels"]["wall_s"] / out["step"]["wall_s"]
    print(
        f"    DICE with wheels / without, same run: kernel "
        f"{out['wheels_over_dice_kernel']:.2f} per step, simulate() repeat "
        f"{out['wheels_over_dice_wall']:.2f}   (no target)"
    )
    return out


if __name__ == "__main__":
    run()
