"""One closed-loop run's set-up and summary: shared by single runs and batches."""

from __future__ import annotations

import math

import numpy as np

from .. import params
from ..core.air_system import corner_forces
from ..core.thruster import ppoly_eval
from ..core.wheels import initial_management_state
from ..engine import closed_loop as cl
from ..engine.flyer import FAULT_NONE, initial_flyer_state
from ..scenario.schema import Scenario
from . import requirements as rq


def initial_loop_state(act, ctl, rng) -> cl.LoopState:
    """Released at home, at rest; valves at neutral; noise processes drawn stationary; the
    wheels (``ctl.wheels``) at their initial speeds, not dumping."""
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
    wheels = ctl.wheels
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
        wheel_speed=wheels.initial_speed.copy(),
        wheel_motor=np.zeros(wheels.spin_inertia.size),
        wheel_mgmt=initial_management_state(),
        wheel_dump=np.zeros(3),
        wheel_peak=np.abs(wheels.initial_speed),
        wheel_metrics=cl.new_wheel_metrics(),
    )


def run_summary(scenario: Scenario, st, step, ctl, dt, static=None) -> dict:
    """The ``summary.json`` of a run, from the kernel's running metrics.

    ``static`` may carry the run-independent parts (authority, runaway, speed limit).
    """
    met = st.metrics[0]
    if static is None:
        static = {
            "authority": params.axis_authority(scenario),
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
    out["wheels"] = wheel_summary(scenario, st, ctl) if scenario.wheels.enabled else None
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


def _finite(values) -> list[float | None]:
    """A JSON-friendly list: ``None`` for an infinite value."""
    return [None if not math.isfinite(v) else float(v) for v in np.atleast_1d(values)]


def wheel_summary(scenario: Scenario, st, ctl) -> dict:
    """The wheels' part of a run's summary, from the kernel's wheel metrics (docs/wheels.md).

    Per wheel: its peak speed and the fraction of its limit, its final speed, the pure-torque
    authority along its axis and the time to empty it when full (from that authority less the
    peak torque the thrusters hold, along the axis; ``None``: never). Per D axis: the peak
    momentum, the capacity, the peak torque the thrusters hold besides dumping (environment, and
    in ``experiment`` mode the wheels' reaction), the pure-torque authority, the dumping need
    and the dumping margin (``None``: no need on that axis). And the dumping: the control
    periods with a dumping torque (their fraction), the times it started, its peak torque; the
    bound of the wrench the valves' dead band may leave off a command (force, torque), and the
    stray force measured while dumping (the thrusters' force less the position command: peak per
    D axis and RMS of its magnitude).
    """
    wm = st.wheel_metrics[0]
    p = ctl.wheels
    hold = np.asarray(wm["peak_hold_torque"], dtype=float)
    budget = params.wheel_budget(scenario, hold)
    periods = float(wm["periods"])
    return {
        "names": [u.name for u in scenario.wheels.units],
        "axes_D": p.axes_D.tolist(),
        "mode": scenario.wheels.mode,
        "management": scenario.wheels.management.form,
        "speed_limit_rad_s": p.speed_limit.tolist(),
        "peak_speed_rad_s": st.wheel_peak.tolist(),
        "peak_speed_fraction": (st.wheel_peak / p.speed_limit).tolist(),
        "final_speed_rad_s": st.wheel_speed.tolist(),
        "peak_momentum_Nms": np.asarray(wm["peak_momentum"]).tolist(),
        "capacity_Nms": budget["capacity_D"].tolist(),
        "peak_hold_torque_Nm": hold.tolist(),
        "authority_Nm": budget["authority_D"].tolist(),
        "need_Nm": budget["need_D"].tolist(),
        "dumping_margin": _finite(budget["margin_D"]),
        "authority_along_Nm": budget["authority_along"].tolist(),
        "full_dump_time_s": _finite(budget["full_dump_time"]),
        "full_dump_time_law_s": _finite(budget["full_dump_time_law"]),
        "dump_periods": int(wm["dump_periods"]),
        "dump_fraction": float(wm["dump_periods"] / periods) if periods else 0.0,
        "dump_events": int(wm["dump_events"]),
        "peak_dump_torque_Nm": np.asarray(wm["peak_dump_torque"]).tolist(),
        "deadband_force_bound_N": budget["deadband_D"][:3].tolist(),
        "deadband_torque_bound_Nm": budget["deadband_D"][3:].tolist(),
        "peak_stray_force_N": np.asarray(wm["peak_stray_force"]).tolist(),
        "rms_stray_force_N": (
            float(np.sqrt(wm["sum_sq_stray_force"] / wm["stray_steps"]))
            if wm["stray_steps"] > 0
            else 0.0
        ),
    }
