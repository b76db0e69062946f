"""The report's air-system part (issue 14): fan and system curves with the operating points at
14.7 and 10.2 psi, thrust against valve position from the model beside the measured table, and
the power and cooling flow. Shown whenever the scenario describes its air system
(``[thrusters.air_system]``), whichever model the closed loop uses."""

from __future__ import annotations

import numpy as np

from .. import params
from ..core import air_system as air
from ..core.constants import CM
from ..plots.style import plt

PRESSURES_PSI = (14.7, 10.2)
"""The cabin pressures the part compares: normal and EVA preparation (thesis 4.3)."""


def _neutral(p, fixed):
    x = np.where(p.single, p.travel, 0.5 * p.travel)
    return np.where(np.isnan(fixed), x, fixed)


def _system_curve(q, m, areas, rho, p):
    """Fan pressure [Pa] the system needs to pass total flow q through module m at these open
    areas: internal losses ``k Q^2 + k_1 Q`` then the plenum ``(Q / S)^2``."""
    s_cond, _ = air._module_conductance(m, areas, rho, p)
    dr = rho / p.fan_reference_density
    return p.internal_k[m] * dr * q * q + p.internal_linear[m] * q + (q / s_cond) ** 2


def curves_figure(p, cases, fixed):
    """Fan curves at the operating speed and system curves (valves at neutral, solid; every valve
    most open, dashed) of module 0 for each ``(label, rho)`` case, with the operating points."""
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    curve = air.fan_curve_of(p)
    neutral = air.nozzle_areas(_neutral(p, fixed), p)
    _, most = air.extreme_area_positions(p)
    opened = air.nozzle_areas(np.where(np.isnan(fixed), most, fixed), p)
    m = 0
    q_top = p.n_parallel[m] * curve.q_free * p.fan_size_ratio**3
    for (label, rho), color in zip(cases, ("#4c72b0", "#dd8452"), strict=False):
        op = air.operating_point(neutral, rho, p)
        n = float(op.speed[m]) / p.fan_reference_speed
        q = np.linspace(0.0, q_top * n, 201)
        dr = rho / p.fan_reference_density
        fan = air.fan_pressure(q, curve, n, dr, p.fan_size_ratio, p.n_parallel[m], p.n_series[m])
        rpm = n * p.fan_reference_speed * 60.0 / (2.0 * np.pi)
        ax.plot(q * 1e3, fan, color=color, lw=1.6, label=f"fans, {label} ({rpm:.0f} rpm)")
        ax.plot(q * 1e3, _system_curve(q, m, neutral, rho, p), color=color, lw=1.0,
                label=f"system, valves at neutral, {label}")  # fmt: skip
        ax.plot(q * 1e3, _system_curve(q, m, opened, rho, p), color=color, lw=1.0, ls="--",
                label=f"system, every valve most open, {label}")  # fmt: skip
        ax.plot(op.flow[m] * 1e3, op.fan_pressure[m], "o", color=color, ms=6)
    ax.set_ylim(0.0, 1.15 * float(ax.get_lines()[0].get_ydata().max()))
    ax.set_xlim(left=0.0)
    ax.set_xlabel("fan flow (through the electronics) [L/s]")
    ax.set_ylabel("pressure rise [Pa]")
    ax.set_title("Fan and system curves; dots: operating points at neutral", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def thrust_figure(scenario, p, rho, fixed):
    """Thruster 1's nozzle and net forces against its valve position from the model (the others
    at neutral), beside the measured table at the same density."""
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    x = np.linspace(0.0, p.travel, 81)
    xs = np.tile(_neutral(p, fixed), (x.size, 1))
    xs[:, 0] = x
    op = air.operating_point(air.nozzle_areas(xs, p), rho, p)
    ta, tb = op.nozzle_thrust[:, 0], op.nozzle_thrust[:, 1]
    name = scenario.thrusters.units[0].name
    ax.plot(x / CM, ta * 1e3, color="#4c72b0", lw=1.6, label=f"model: {name} nozzle A")
    if not p.single[0]:
        ax.plot(x / CM, tb * 1e3, color="#dd8452", lw=1.6, label=f"model: {name} nozzle B")
        ax.plot(x / CM, (ta - tb) * 1e3, color="k", lw=1.6, label=f"model: {name} net")
    fc = scenario.thrusters.force_curve
    curve = params.force_curve(fc)
    scale = params.density_ratio(scenario)
    scale *= scenario.thrusters.units[0].force_scale
    fa, fb = curve.nozzle_forces(x)
    ax.plot(x / CM, fa * scale * 1e3, color="#4c72b0", lw=1.0, ls="--", label="table: nozzle A")
    ax.plot(np.asarray(fc.valve_position_cm), curve.force_a_N * scale * 1e3, "o", ms=4,
            color="#4c72b0", label=f"measured ({fc.source})")  # fmt: skip
    if not p.single[0]:
        ax.plot(x / CM, (fa - fb) * scale * 1e3, color="k", lw=1.0, ls="--", label="table: net")
    ax.set_xlabel("valve position [cm]")
    ax.set_ylabel("force [mN]")
    ax.set_title(
        f"Thrust against valve position at {scenario.cabin.pressure_psi:g} psi, the other "
        "valves at neutral",
        fontsize=9,
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return fig


AXES6 = ("force x", "force y", "force z", "torque x", "torque y", "torque z")


def air_system_part(scenario, figs: dict, png) -> dict | None:
    """The template's ``air_system`` dict (None without ``[thrusters.air_system]``); adds the
    figures ``air_curves`` and ``air_thrust`` to ``figs`` through ``png``."""

    if scenario.thrusters.air_system is None:
        return None
    p = params.air_system_params(scenario)
    fixed = params.failed_valve_positions(scenario)
    if scenario.thrusters.model != "plenum":
        fixed = np.full(fixed.size, np.nan)  # the table model keeps failed valves at neutral
    cases = []
    for psi in PRESSURES_PSI:
        s = scenario.with_overrides({"cabin.pressure_psi": psi})
        cases.append((f"{psi:g} psi", s.cabin.density))
    figs["air_curves"] = png(curves_figure(p, cases, fixed))
    figs["air_thrust"] = png(thrust_figure(scenario, p, scenario.cabin.density, fixed))
    neutral = _neutral(p, fixed)
    rows = []
    for label, rho in cases:
        op = air.operating_point(air.nozzle_areas(neutral, p), rho, p)
        low = air.cooling_floor(p, rho, fixed)
        x1 = neutral.copy()
        x1[0] = 0.0
        f1 = air.thruster_forces(x1, rho, p)[0]
        rows.append(
            {
                "label": label,
                "flow_L_s": float(np.min(op.flow)) * 1e3,
                "least_flow_L_s": float(np.min(low.flow)) * 1e3,
                "plenum_Pa": float(np.max(op.plenum_pressure)),
                "speed_rpm": float(np.mean(op.speed)) * 60.0 / (2.0 * np.pi),
                "air_W": float(np.sum(op.air_power)),
                "electrical_W": float(np.sum(op.electrical_power)),
                "full_on_mN": float(f1) * 1e3,
            }
        )
    attained = params.authority_attained(scenario)
    return {
        "model": scenario.thrusters.model,
        "not_attained": [a for a, ok in zip(AXES6, attained, strict=True) if not ok],
        "source": scenario.thrusters.air_system.source,
        "first": scenario.thrusters.units[0].name,
        "rows": rows,
        "limit_L_s": (
            None
            if scenario.requirements.min_cooling_flow_m3_s is None
            else scenario.requirements.min_cooling_flow_m3_s * 1e3
        ),
    }
