"""One closed-loop run's set-up and summary: shared by single runs and batches."""

from __future__ import annotations

import math

import numpy as np

from ..core.air_system import corner_forces
from ..core.thruster import ppoly_eval
from ..engine import closed_loop as cl
from ..engine.flyer import FAULT_NONE, initial_flyer_state
from ..scenario import build
from ..scenario.schema import Scenario
from . import requirements as rq


def initial_loop_state(act, ctl, rng) -> cl.LoopState:
    """Released at home, at rest; valves at neutral; noise processes drawn stationary."""
    m = act.positions_D.shape[0]
    valve = np.clip(act.neutral + act.calibration, 0.0, act.travel)
    if act.plenum:
        valve = np.where(act.failed, act.neutral, valve)  # a failed valve is stuck exactly
        lag, _ = corner_forces(act.air, act.rho, valve[None, :])
        lag = lag[0]
    else:
        lag = np.array(
            [
                act.gain_a[i] * act.scale * ppoly_eval(act.breaks, act.coef, valve[i])
                - act.gain_b[i]
                * act.scale
                * ppoly_eval(act.breaks, act.coef, act.travel - valve[i])
                for i in range(m)
            ]
        )
    if not act.enabled:
        lag[:] = 0.0
    eta = rng.standard_normal((2, m)) if act.noise_on else np.zeros((2, m))
    flyer = initial_flyer_state()
    sample = np.concatenate([flyer[0:3], flyer[6:10]])
    nbuf = ctl.latency_steps // ctl.sensor_ratio + 1
    metrics = cl.new_metrics()
    return cl.LoopState(
        flyer=flyer,
        valve=valve,
        lag=lag,
        eta=eta,
        voltage=np.zeros(m),
        f_cmd=np.zeros(m),
        integ=np.zeros(6),
        deriv=np.zeros(6),
        y_prev=np.zeros(6),
        wrench_cmd=np.zeros(6),
        thesis_x=np.zeros((6, 2)),
        thesis_u=np.zeros(6),
        ref=np.zeros((3, 3)),
        ref_next=np.zeros((2, 3)),
        target=np.zeros(3),
        move_dir=np.zeros(3),
        meas_buf=np.tile(sample, (nbuf, 1)),
        meas=sample.copy(),
        jet_prev=np.zeros(7),
        work=np.zeros((5, 6)),
        metrics=metrics,
        fault=np.array([FAULT_NONE, 0, -1], dtype=np.int64),
    )


def run_summary(scenario: Scenario, st, step, ctl, dt, static=None) -> dict:
    """The ``summary.json`` of a run, from the kernel's running metrics.

    ``static`` may carry the run-independent parts (authority, runaway, speed limit).
    """
    met = st.metrics[0]
    if static is None:
        static = {
            "authority": build.axis_authority(scenario),
            "runaway": rq.runaway(scenario),
            "speed_limit_m_s": rq.speed_limit(scenario),
            "air_system": rq.air_system(scenario),
        }
    auth = static["authority"]
    peak_f = met["peak_dist_force"]
    peak_t = met["peak_dist_torque"]

    out = {
        "scenario": scenario.name,
        "kind": "run",
        "duration_s": scenario.simulation.duration_s,
        "dt_s": dt,
        "seed": scenario.simulation.seed,
        "step": step or None,
        "peak_speed_m_s": float(met["peak_speed"]),
        "rms_position_error_m": float(math.sqrt(met["sum_sq_err"] / max(met["count"], 1))),
        "max_position_error_m": float(met["max_err"]),
        "settling_time_s": None,
        "overshoot_m": None,
        "saturated_fraction": float(met["saturated"] / max(1, met["count"] / ctl.ratio)),
        "peak_thrust_N": float(met["peak_thrust"]),
        "authority": {"force_N": auth[:3].tolist(), "torque_Nm": auth[3:].tolist()},
        "peak_disturbance": {"force_N": peak_f.tolist(), "torque_Nm": peak_t.tolist()},
        "margin": {"force": rq.margins(auth[:3], peak_f), "torque": rq.margins(auth[3:], peak_t)},
        "runaway": static["runaway"],
        "speed_limit_m_s": static["speed_limit_m_s"],
        "fault_step": int(st.fault[1]) if st.fault[0] != FAULT_NONE else None,
        "fault_time_s": float(st.fault[1] * dt) if st.fault[0] != FAULT_NONE else None,
        "fault_state": st.flyer.tolist() if st.fault[0] != FAULT_NONE else None,
        "air_field_outside_s": None,
        "air_field_first_outside_s": None,
    }
    if static.get("air_system") is not None:
        out["air_system"] = static["air_system"]
    if scenario.disturbances.air_field.enabled:
        first = met["first_outside_field"]
        out["air_field_outside_s"] = float(met["outside_field_steps"] * dt)
        out["air_field_first_outside_s"] = float(first * dt) if first >= 0 else None
    if ctl.wp_step.size:
        t_move = float(ctl.wp_step[-1] * dt)
        last = met["settle_step"]
        end = met["last_step"]
        settled = last < end
        out["settling_time_s"] = max(0.0, (last + 1) * dt - t_move) if settled else None
        out["overshoot_m"] = float(met["overshoot"])
        out["settle_band_m"] = scenario.control.settle_band_m
    return out
