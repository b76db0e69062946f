"""Every requirement check in one place (MODEL.md section 16; thesis section 4.1).

The run summary, the CLI, the report, the sweep summary, the figures and ``verify`` all take
their checks from here, so that a limit or a rule is written once.

A :class:`Check` holds a value, its limit and the sense of the comparison; its ``slack`` is the
normalised distance to the limit (``value / limit`` for a lower bound, ``limit / value`` for an
upper bound), at least 1 when it passes, so that checks of different units can be ranked.
``gating`` checks decide the verdict; the others are design targets, shown beside them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import params
from ..quantities import requirements as rq
from ..scenario.schema import Scenario

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Check:
    """One requirement of one case.

    key : stable identifier, e.g. ``margin_force_x``, ``runaway_energy``.
    name : what it is, for people.
    value : the measured value (``inf`` for a margin with no disturbance), in ``unit``.
    limit : the bound, in ``unit``.
    sense : ``">="`` (value must reach the limit) or ``"<="`` (must stay under it).
    detail : how the value came about, for people.
    gating : whether it decides the verdict (False: a design target).
    priority : among failing checks, lower is named first (a count of runs that left the cabin
        follows the margins that explain it).
    digits : significant figures of the value's text (a fraction near its limit needs more).
    """

    key: str
    name: str
    value: float | None
    limit: float
    sense: str
    unit: str = ""
    detail: str = ""
    gating: bool = True
    priority: int = 0
    digits: int = 3

    @property
    def ok(self) -> bool:
        if self.value is None:
            return False
        return self.value >= self.limit if self.sense == ">=" else self.value <= self.limit

    @property
    def slack(self) -> float:
        """Normalised distance to the limit: >= 1 passes, < 1 fails."""
        v = self.value
        if v is None:
            return 0.0
        if self.sense == ">=":
            return math.inf if math.isinf(v) else v / self.limit
        return math.inf if v <= 0 else self.limit / v

    def value_text(self) -> str:
        return format_value(self.value, self.unit, self.digits)

    def limit_text(self) -> str:
        if math.isinf(self.limit):
            return "none"
        return f"{self.sense} {format_value(self.limit, self.unit)}"

    def to_dict(self) -> dict:
        return {
            "key": self.key,
            "name": self.name,
            "value": None if self.value is None or math.isinf(self.value) else self.value,
            "limit": None if math.isinf(self.limit) else self.limit,
            "sense": self.sense,
            "unit": self.unit,
            "ok": self.ok,
            "slack": None if math.isinf(self.slack) else self.slack,
            "gating": self.gating,
            "detail": self.detail,
        }


def format_value(v, unit: str = "", digits: int = 3) -> str:
    """Significant figures; ``> 1000`` for a huge dimensionless margin; ``inf`` for none."""
    if v is None:
        return "not reached"
    if math.isinf(v):
        return "no disturbance" if not unit else "inf"
    if not unit and v > 1000:
        return "> 1000"
    text = f"{v:.{digits}g}"
    return f"{text} {unit}".strip()


# --------------------------------------------------------------------------- scenario-level rules
def speed_limit(scenario: Scenario) -> float:
    """[m/s] the speed limit under control: given, or the impact-energy speed sqrt(2 E / m)."""
    req = scenario.requirements
    if req.max_speed_m_s is not None:
        return req.max_speed_m_s
    return float(rq.impact_speed(req.impact_energy_limit_J, scenario.freeflyer.mass_kg))


def runaway(scenario: Scenario) -> dict:
    """Runaway safety of a scenario (:func:`middeck.quantities.requirements.runaway`): every
    working thruster stuck full on in the worst combination, over
    ``requirements.runaway_distance_m``, against ``requirements.impact_energy_limit_J``."""
    _, dirs, _, _ = params.thruster_geometry(scenario)
    req = scenario.requirements
    return rq.runaway(
        params.thruster_set(scenario),
        dirs,
        req.runaway_distance_m,
        req.impact_energy_limit_J,
        scenario.freeflyer.mass_kg,
    )


def air_system(scenario: Scenario) -> dict | None:
    """The air system's outputs a design is judged on (plenum model; None with the table).

    ``min_cooling_flow_m3_s``: the least fan flow through the electronics over the valve box,
    the smallest over the modules (every working valve at its least open position, where the
    fans deliver least; :func:`middeck.core.air_system.cooling_floor`), with ``limit_m3_s``
    (``requirements.min_cooling_flow_m3_s``, None: not checked) and ``ok``; per module the
    least flow, and with every valve at neutral the flow, plenum pressure and electrical power;
    the plenum pressure of the allocation's floor state (every valve most open);
    ``authority_attained`` (6,) whether each axis's authority came with valve positions checked
    to give it (:func:`middeck.params.authority_attained`; False: the guaranteed box's
    value, which holds, without a valve set found for it).
    """
    if scenario.thrusters.model != "plenum":
        return None
    lim = params.plenum_limits(scenario)
    low, neutral, floor = lim["cooling"], lim["neutral"], lim["floor"]
    least = float(np.min(low.flow))
    limit = scenario.requirements.min_cooling_flow_m3_s
    return {
        "min_cooling_flow_m3_s": least,
        "limit_m3_s": limit,
        "ok": None if limit is None else bool(least >= limit),
        "module_min_flow_m3_s": low.flow.tolist(),
        "neutral_flow_m3_s": neutral.flow.tolist(),
        "neutral_plenum_pressure_Pa": neutral.plenum_pressure.tolist(),
        "neutral_electrical_power_W": neutral.electrical_power.tolist(),
        "neutral_air_power_W": neutral.air_power.tolist(),
        "floor_plenum_pressure_Pa": floor.plenum_pressure.tolist(),
        "authority_attained": [bool(v) for v in params.authority_attained(scenario)],
    }


def cooling_check(scenario: Scenario, air: dict | None = None) -> Check | None:
    """The cooling flow through the electronics against its limit (requirement 6), or None when
    the scenario does not check it (table model, or no ``requirements.min_cooling_flow_m3_s``)."""
    air = air_system(scenario) if air is None else air
    limit = scenario.requirements.min_cooling_flow_m3_s
    if air is None or limit is None:
        return None
    flows = ", ".join(f"{q * 1e3:.3g}" for q in air["module_min_flow_m3_s"])
    return Check(
        key="cooling_flow",
        name="cooling flow through the electronics (least, any valve positions)",
        value=air["min_cooling_flow_m3_s"],
        limit=limit,
        sense=">=",
        unit="m^3/s",
        detail=f"per module {flows} L/s with every valve least open",
    )


def bang_bang_time(distance_m: float, authority_N: float, mass_kg: float) -> float:
    """[s] rest-to-rest time at full thrust
    (:func:`middeck.quantities.requirements.bang_bang_time`)."""
    return float(rq.bang_bang_time(distance_m, authority_N, mass_kg))


def step_limits(scenario: Scenario, axis: str, distance_m: float) -> tuple[float, float, float]:
    """(bang-bang time [s], settling limit [s], overshoot limit [m]) of a step along ``axis``."""
    req = scenario.requirements
    auth = params.axis_authority(scenario)[AXES.index(axis)]
    t_bb = bang_bang_time(distance_m, auth, scenario.freeflyer.mass_kg)
    return t_bb, req.step_settle_factor * t_bb, req.step_overshoot_fraction * abs(distance_m)


def margins(authority, peak) -> list[float | None]:
    """Authority margins per axis, ``None`` where there is no disturbance (JSON-friendly)."""
    m = rq.authority_margin(authority, peak)
    return [None if math.isinf(v) else float(v) for v in np.atleast_1d(m)]


# --------------------------------------------------------------------------- checks of one case
def margin_checks(scenario: Scenario, summary: dict) -> list[Check]:
    """Force and torque authority margin on each axis, from a run summary."""
    req = scenario.requirements
    out = []
    for kind, unit, part in (("force", "N", "force_N"), ("torque", "N m", "torque_Nm")):
        for i, ax in enumerate(AXES):
            m = summary["margin"][kind][i]
            auth = summary["authority"][part][i]
            peak = summary["peak_disturbance"][part][i]
            prep = "along" if kind == "force" else "about"
            out.append(
                Check(
                    key=f"margin_{kind}_{ax}",
                    name=f"authority margin, {kind} {prep} {ax}",
                    value=math.inf if m is None else m,
                    limit=req.min_margin,
                    sense=">=",
                    detail=f"{auth:.3g} / {peak:.3g} {unit}",
                )
            )
    return out


def runaway_check(scenario: Scenario, r: dict | None = None) -> Check:
    r = runaway(scenario) if r is None else r
    return Check(
        key="runaway_energy",
        name="runaway impact energy",
        value=r["impact_energy_J"],
        limit=r["limit_J"],
        sense="<=",
        unit="J",
        detail=(
            f"{r['max_net_force_N'] * 1e3:.3g} mN over {r['distance_m']:g} m, "
            f"{r['impact_speed_m_s']:.3g} m/s"
        ),
    )


def run_checks(scenario: Scenario, hold: dict, step: dict | None = None) -> list[Check]:
    """Every requirement of a case: margins and hold error from the hold summary, runaway, peak
    speed over the hold (and the step), and, with a step summary, its settling and overshoot
    (design targets)."""
    req = scenario.requirements
    checks = margin_checks(scenario, hold)
    checks.append(runaway_check(scenario, hold.get("runaway")))
    peak_v = hold["peak_speed_m_s"]
    where = "hold"
    if step is not None:
        peak_v = max(peak_v, step["peak_speed_m_s"])
        where = "hold and step"
    checks.append(
        Check(
            key="peak_speed",
            name=f"peak speed under control ({where})",
            value=peak_v,
            limit=speed_limit(scenario),
            sense="<=",
            unit="m/s",
        )
    )
    checks.append(
        Check(
            key="hold_rms",
            name="hold error (RMS over the run)",
            value=hold["rms_position_error_m"],
            limit=req.hold_rms_error_m,
            sense="<=",
            unit="m",
            detail=f"max {hold['max_position_error_m'] * 1e3:.3g} mm",
        )
    )
    if scenario.wheels.enabled and hold.get("wheels"):
        checks.extend(wheel_checks(scenario, hold["wheels"]))
    cool = cooling_check(scenario, hold.get("air_system"))
    if cool is not None:
        checks.append(cool)
    if step is not None and step.get("step"):
        checks.extend(step_checks(scenario, step))
    return checks


def wheel_checks(scenario: Scenario, wheels: dict) -> list[Check]:
    """The reaction wheels' requirements (issue 17, docs/wheels.md) from a run summary's
    ``wheels`` part: every wheel within its speed limit over the run; the torque authority left
    for dumping after the disturbances, per axis; the time to empty a full wheel (gating when
    ``wheels.requirements.max_dump_time_s`` is given, a design target otherwise)."""
    req = scenario.wheels.requirements
    names = wheels["names"]
    frac = wheels["peak_speed_fraction"]
    i = int(np.argmax(frac))
    out = [
        Check(
            key="wheel_speed",
            name="wheel speed within its limit (peak over the run)",
            value=float(frac[i]),
            limit=1.0,
            sense="<=",
            detail=(
                f"{names[i]} {wheels['peak_speed_rad_s'][i]:.4g} of "
                f"{wheels['speed_limit_rad_s'][i]:.4g} rad/s"
            ),
            digits=4,
        )
    ]
    for j, ax in enumerate(AXES):
        m = wheels["dumping_margin"][j]
        out.append(
            Check(
                key=f"dumping_margin_{ax}",
                name=f"torque left for dumping, about {ax}",
                value=math.inf if m is None else m,
                limit=req.min_dumping_margin,
                sense=">=",
                detail=(
                    f"({wheels['authority_Nm'][j]:.3g} - {wheels['peak_hold_torque_Nm'][j]:.3g})"
                    f" / {wheels['need_Nm'][j]:.3g} N m"
                ),
            )
        )
    times = [math.inf if t is None else t for t in wheels["full_dump_time_s"]]
    k = int(np.argmax(times))
    law = wheels["full_dump_time_law_s"][k]
    out.append(
        Check(
            key="wheel_dump_time",
            name="time to dump a full wheel",
            value=None if math.isinf(times[k]) else times[k],
            limit=math.inf if req.max_dump_time_s is None else req.max_dump_time_s,
            sense="<=",
            unit="s",
            detail=f"{names[k]}" + ("" if law is None else f"; {law:.3g} s under the law"),
            gating=req.max_dump_time_s is not None,
        )
    )
    return out


def step_checks(scenario: Scenario, step: dict) -> list[Check]:
    """Settling time and overshoot of a step (design targets, MODEL.md section 15)."""
    axis, dist = next(iter(step["step"].items()))
    t_bb, t_lim, over_lim = step_limits(scenario, axis, dist)
    band = step.get("settle_band_m", scenario.control.settle_band_m)
    factor = scenario.requirements.step_settle_factor
    return [
        Check(
            key="step_settling",
            name=f"{dist:g} m step along {axis}: settling within {band * 100:g} cm",
            value=step["settling_time_s"],
            limit=t_lim,
            sense="<=",
            unit="s",
            detail=f"{factor:g} x bang-bang {t_bb:.3g} s",
            gating=False,
        ),
        Check(
            key="step_overshoot",
            name=f"{dist:g} m step along {axis}: overshoot",
            value=step["overshoot_m"],
            limit=over_lim,
            sense="<=",
            unit="m",
            detail=f"{scenario.requirements.step_overshoot_fraction * 100:g} % of the step",
            gating=False,
        ),
    ]


@dataclass(frozen=True)
class Verdict:
    """The outcome of a list of checks: pass or fail, and the check that decides it."""

    ok: bool
    worst: Check | None  # the failing check with the smallest slack, or the tightest passing one
    failing: tuple[Check, ...]

    def headline(self) -> str:
        if self.worst is None:
            return "no requirement to check"
        w = self.worst
        if not self.ok:
            more = f" (and {len(self.failing) - 1} more)" if len(self.failing) > 1 else ""
            return f"FAIL: {w.name} {w.value_text()}, limit {w.limit_text()}{more}"
        return f"PASS: tightest requirement {w.name} {w.value_text()}, limit {w.limit_text()}"


def verdict(checks: list[Check]) -> Verdict:
    """Pass when every gating check passes; the worst is the smallest slack among them."""
    gating = [c for c in checks if c.gating]
    failing = tuple(sorted((c for c in gating if not c.ok), key=lambda c: (c.priority, c.slack)))
    worst = failing[0] if failing else (min(gating, key=lambda c: c.slack) if gating else None)
    return Verdict(ok=not failing, worst=worst, failing=failing)


# --------------------------------------------------------------------------- many runs at once
def _nan_to(a: np.ndarray, value: float) -> np.ndarray:
    return np.where(np.isnan(a), value, a)


def batch_checks(ds, base: Scenario) -> dict[str, np.ndarray]:
    """Per requirement of a batch or sweep Dataset: a boolean array over its runs (True = met).

    ``ds`` has ``status`` (run), ``margin_force``/``margin_torque`` (run, axis),
    ``rms_position_error_m``, ``peak_speed_m_s`` and ``runaway_energy_J`` (run); with wheels
    also ``wheel_peak_speed_fraction`` (run, wheel) or (run,), ``dumping_margin`` (run, axis)
    and ``wheel_full_dump_time`` (run, wheel) or (run,).
    """
    req = base.requirements
    ok = np.asarray(ds.status.values) == 0
    margin = np.minimum(
        np.nanmin(ds.margin_force.values, axis=1), np.nanmin(ds.margin_torque.values, axis=1)
    )
    limit_v = speed_limit(base)
    met = {
        f"authority margin >= {req.min_margin:g} on every axis": margin >= req.min_margin,
        f"RMS position error <= {req.hold_rms_error_m * 1e3:g} mm": np.asarray(
            ds.rms_position_error_m.values
        )
        <= req.hold_rms_error_m,
        f"peak speed <= {limit_v:.3g} m/s": np.asarray(ds.peak_speed_m_s.values) <= limit_v,
        f"runaway impact energy <= {req.impact_energy_limit_J:g} J": np.asarray(
            ds.runaway_energy_J.values
        )
        <= req.impact_energy_limit_J,
    }
    if "wheel_peak_speed_fraction" in ds and base.wheels.enabled:
        # (run, wheel) in a batch's Dataset, (run,) the highest over the wheels in a sweep's
        # store; NaN rows are runs without wheels, which these requirements do not concern
        n = ok.size
        frac = np.asarray(ds.wheel_peak_speed_fraction.values, dtype=float).reshape(n, -1)
        none = np.all(np.isnan(frac), axis=1)
        met["wheel speed within its limit"] = none | (np.nanmax(_nan_to(frac, 0.0), axis=1) <= 1.0)
        wr = base.wheels.requirements
        lim = wr.min_dumping_margin
        dm = np.asarray(ds.dumping_margin.values, dtype=float).reshape(n, -1)
        met[f"dumping margin >= {lim:g} on every axis"] = none | (
            np.min(_nan_to(dm, np.inf), axis=1) >= lim
        )
        if wr.max_dump_time_s is not None and "wheel_full_dump_time" in ds:
            t = np.asarray(ds.wheel_full_dump_time.values, dtype=float).reshape(n, -1)
            met[f"time to dump a full wheel <= {wr.max_dump_time_s:g} s"] = none | (
                np.max(_nan_to(t, 0.0), axis=1) <= wr.max_dump_time_s
            )
    limit_q = req.min_cooling_flow_m3_s
    if limit_q is not None and "min_cooling_flow_m3_s" in ds:
        met[f"cooling flow >= {limit_q * 1e3:.3g} L/s"] = (
            np.asarray(ds.min_cooling_flow_m3_s.values) >= limit_q
        )
    out = {"completed without fault": ok}
    out.update({k: np.asarray(v) & ok for k, v in met.items()})
    return out
