"""The thesis's open-loop disturbance survey (chapter 3).

The free-flyer is released at home, at rest in the cabin, and drifts under the enabled
disturbances; every source's force and torque is recorded along the way.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .. import params
from ..core import sources as src
from ..core.rotations import rotvec_from_quat
from ..engine.flyer import (
    FAULT_LEFT_FIELD,
    FAULT_NONE,
    allocate_records,
    drift_kernel,
    initial_flyer_state,
)
from ..engine.host import propagate_host
from ..scenario.schema import Scenario
from .results import coords, provenance, scalar, vector

HOST_VARIABLES = {
    "host_force_drag": ("force_drag", "N", "drag force on the host"),
    "host_force_srp": ("force_srp", "N", "solar radiation force on the host"),
    "host_torque_gravity_gradient": ("torque_gg", "N m", "gravity-gradient torque on the host"),
    "host_torque_drag": ("torque_drag", "N m", "drag torque on the host about its CM"),
    "host_torque_srp": ("torque_srp", "N m", "solar radiation torque on the host about its CM"),
}


class SimulationFault(RuntimeError):
    """A run that went non-finite or left the cabin; carries the time and the failing state."""

    def __init__(self, message: str, time_s: float, state: np.ndarray, code: int, run: int = 0):
        self.time_s = time_s
        self.state = state
        self.code = code
        self.run = run
        super().__init__(message)


class WorkerDied(SimulationFault):
    """A process that was flying runs died (a crash such as a segmentation fault, the
    out-of-memory killer, a kill): the runs it held are named. The command exits 3, like a
    numerical fault."""

    def __init__(self, message: str, run: int = 0):
        super().__init__(message, math.nan, None, 1, run)


def worker_died_message(what: str, attempts: int | None = None) -> str:
    """One line saying that the worker flying ``what`` (its runs) died, and what to do."""
    tries = f" on all {attempts} attempts" if attempts and attempts > 1 else ""
    return (
        f"{what}: the worker process flying them died{tries} (killed by a signal: a crash such "
        "as a segmentation fault, the out-of-memory killer, or a kill); run one of them alone "
        "with `middeck run` to see its error, and report a crash"
    )


def fault_message(code: int, step: int, dt: float, state: np.ndarray, run: int = 0) -> str:
    """One line describing a stopped run, its time, state and the likely cause."""
    t = step * dt
    r = ", ".join(f"{v:.4g}" for v in state[0:3])
    v = ", ".join(f"{x:.4g}" for x in state[3:6])
    if code == 1:
        cause = (
            "non-finite state; likely cause: an unstable gain or a step too large for the dynamics"
        )
    elif code == FAULT_LEFT_FIELD:
        cause = (
            "a shell point of the free-flyer left the air field's extent "
            '(disturbances.air_field.outside = "stop"); likely cause: a field that does not '
            "cover the cabin box plus the free-flyer's reach, or a free-flyer that drifted away"
        )
    else:
        cause = (
            "the free-flyer left the cabin box (cabin.box_min_C_m / box_max_C_m); likely "
            "cause: an unstable controller, or a disturbance beyond the thrusters' authority"
        )
    return f"run {run} stopped at t = {t:.6g} s: {cause}; position_m = [{r}], velocity_m_s = [{v}]"


def survey(
    scenario: Scenario, duration_s: float | None = None, dt_s: float | None = None
) -> xr.Dataset:
    """Run the open-loop disturbance survey of a scenario.

    Parameters
    ----------
    scenario : a validated scenario.
    duration_s, dt_s : override ``scenario.survey`` (thesis: 420 s at 1 s).

    Returns
    -------
    xarray.Dataset with dims ``time`` and ``axis``: ``position``, ``velocity`` (C), ``attitude``
    (rotation vector of D relative to C), ``angular_velocity`` (D relative to C, in D),
    ``force_<source>`` (C) and ``torque_<source>`` (D) for every source and ``total``, the
    host-level ``host_*`` variables (B), ``sunlit`` and ``density``.

    The attributes say when the free-flyer left the cabin box (``left_cabin_time_s``, -1 if
    never) and, with an air field, how long a shell point was outside the field's extent
    (``air_field_outside_s``: the steps that end outside, times dt) and when it first was
    (``air_field_first_outside_s``, -1 if never).

    Reaction wheels, when enabled, are held at their initial speeds (a survey has no controller
    to drive them): the free-flyer feels their gyroscopic torque, which is not a disturbance
    source and is in no ``torque_*`` variable (:func:`middeck.params.held_wheels`).

    Raises
    ------
    SimulationFault if the drift goes non-finite, leaves the cabin box, or leaves the air field
    under ``disturbances.air_field.outside = "stop"``.
    """
    overrides = {}
    if duration_s is not None:
        overrides["survey.duration_s"] = float(duration_s)
    if dt_s is not None:
        overrides["survey.dt_s"] = float(dt_s)
    if overrides:
        scenario = scenario.with_overrides(overrides)
    dt = scenario.survey.dt_s
    steps = round(scenario.survey.duration_s / dt)
    hs, _ = propagate_host(params.host_config(scenario), steps, dt)
    fp = params.flyer_params(scenario, steps * dt)
    state = initial_flyer_state()
    rec = allocate_records(steps + 1)
    fault = np.array([FAULT_NONE, 0, -1], dtype=np.int64)
    hold = scenario.survey.trajectory == "home"
    wheels = params.held_wheels(scenario)
    if wheels is None:
        drift_kernel(state, 0, steps, dt, hs, fp, 1, rec, fault, False, hold)
    else:
        drift_kernel(state, 0, steps, dt, hs, fp, 1, rec, fault, False, hold, wheels)
    if fault[0] != FAULT_NONE:
        msg = fault_message(int(fault[0]), int(fault[1]), dt, state)
        raise SimulationFault(msg, fault[1] * dt, state.copy(), int(fault[0]))
    ds = survey_dataset(scenario, hs, rec, steps, dt)
    ds.attrs["trajectory"] = scenario.survey.trajectory
    ds.attrs["left_cabin_time_s"] = float(fault[2] * dt) if fault[2] >= 0 else -1.0
    if scenario.disturbances.air_field.enabled:
        ds.attrs.update(field_exit_attrs(rec, fp.air_field, dt))
    return ds


def field_exit_attrs(rec, field, dt: float) -> dict:
    """How long the drift had a shell point outside the air field, from its records.

    Counts the recorded states after t = 0 (one per step: those that end a step), with the
    shell geometry of :func:`middeck.core.airfield.air_field_wrench_C`.
    """
    from ..core.airfield import air_field_wrench_C
    from ..core.rotations import dcm_from_quat

    pos, quat = rec.position[1:], rec.quat_DC[1:]
    good = np.all(np.isfinite(pos), axis=-1) & np.all(np.isfinite(quat), axis=-1)
    pos, quat = pos[good], quat[good]
    out = np.zeros(0, dtype=np.int64)
    if pos.size:
        zero = np.zeros_like(pos)
        dcm_CD = dcm_from_quat(quat).swapaxes(-1, -2)
        _, _, n_out = air_field_wrench_C(pos, zero, dcm_CD, zero, 0.0, field)
        out = np.flatnonzero(n_out > 0)
    return {
        "air_field_outside_s": float(out.size * dt),
        "air_field_first_outside_s": float((out[0] + 1) * dt) if out.size else -1.0,
    }


def source_variables(src_force, src_torque, lead=()) -> dict:
    """``force_<source>`` (C) and ``torque_<source>`` (D) for every source that has one, and the
    totals, from the kernel's per-source arrays ``(..., N_SOURCES, 3)``."""
    dims = (*lead, "time", "axis")
    out = {}
    for name in src.FORCE_SOURCES:
        out[f"force_{name}"] = vector(
            src_force[..., src.INDEX[name], :], "N", "C", f"{src.label(name)}: force", dims
        )
    out["force_total"] = vector(src_force.sum(axis=-2), "N", "C", src.TOTAL_LABEL, dims)
    for name in src.TORQUE_SOURCES:
        out[f"torque_{name}"] = vector(
            src_torque[..., src.INDEX[name], :], "N m", "D", f"{src.label(name)}: torque", dims
        )
    out["torque_total"] = vector(src_torque.sum(axis=-2), "N m", "D", src.TOTAL_LABEL, dims)
    for name, var in out.items():
        _, source = src.split_variable(name)
        var.attrs["source_kind"] = "total" if source == "total" else src.BY_NAME[source].kind
    return out


def survey_dataset(scenario, hs, rec, steps, dt) -> xr.Dataset:
    """Assemble the survey Dataset from host series and drift records."""
    t = np.arange(steps + 1) * dt
    even = slice(0, None, 2)
    data = {
        "position": vector(rec.position, "m", "C", "free-flyer CM relative to home"),
        "velocity": vector(rec.velocity, "m/s", "C", "free-flyer velocity relative to the cabin"),
        "attitude": vector(
            rotvec_from_quat(rec.quat_DC), "rad", "C", "rotation vector of D relative to C"
        ),
        "angular_velocity": vector(
            rec.omega_DC_D, "rad/s", "D", "angular velocity of D relative to C"
        ),
    }
    data.update(source_variables(rec.src_force, rec.src_torque))
    for out, (field, unit, long) in HOST_VARIABLES.items():
        data[out] = vector(getattr(hs, field)[even], unit, "B", long)
    data["host_omega"] = vector(hs.omega_B[even], "rad/s", "B", "host inertial angular velocity")
    data["sunlit"] = scalar(hs.sunlit[even].astype(np.int8), "1", "host outside the umbra")
    data["sunlit"].attrs.update(
        {"flag_values": np.array([0, 1], np.int8), "flag_meanings": "umbra sunlit"}
    )
    data["density"] = scalar(hs.density[even], "kg/m^3", "atmospheric density at the host")
    data["density"].attrs["standard_name"] = "air_density"
    ds = xr.Dataset(data, coords=coords(t))
    ds.attrs.update(provenance(scenario, kind="survey", dt_s=dt, duration_s=steps * dt))
    return ds
