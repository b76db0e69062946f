"""Why a verdict is what it is: the requirement that decides it, its case in words, its cause.

The deciding requirement is the authority margin that fails by the most on the screening model
(the free-flyer at home and at rest: the cause, before its consequences), else the confirmed
margin that fails by the most, else the gating requirement that fails by the most (the runaway
energy of the ISS flyer). When everything passes it is the tightest margin. The other failing
requirements are its consequences (the hold error, runs that left the box, the step).

The cause is one sentence from the budget at the deciding point: the sources that push along
the deciding axis at the moment of its peak, each with its share (the host's sources from the
screening model's own kernel, source by source; the cabin air, jets and ventilation drag, as the
rest of the screened total), against the authority along that axis at the point's cabin density.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import sources as src
from .screen import AXIS_KEYS, Screen

MARGIN_KEYS = (*AXIS_KEYS, "margin_direction")

SURFACE_WORDS = {
    1: "nose",
    2: "tail",
    3: "payload bay",
    4: "belly",
    5: "starboard side",
    6: "port side",
}
"""The host's surfaces in words (MODEL.md section 2)."""

SHARE = 0.05
"""Sources below this share of the peak are not named."""


def attitude_words(option) -> str:
    """An attitude in words (``belly forward, tail to Earth``)."""
    if isinstance(option, dict):
        f, e = option.get("forward_surface"), option.get("earth_surface")
        if f in SURFACE_WORDS and e in SURFACE_WORDS:
            return f"{SURFACE_WORDS[f]} forward, {SURFACE_WORDS[e]} to Earth"
        if "euler321_deg" in option:
            return f"Euler 3-2-1 {option['euler321_deg']} deg"
    return str(option)


def _num(v, digits=3) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_num(x, digits) for x in v) + "]"
    return f"{v:.{digits}g}" if isinstance(v, float) else str(v)


WORDS = {
    "orbit.altitude_km": lambda v: f"{v:.0f} km",
    "cabin.pressure_psi": lambda v: f"{v:.1f} psi",
    "orbit.noon_time_s": lambda v: f"noon at {v:.0f} s",
    "orbit.argument_of_latitude_deg": lambda v: f"argument of latitude {v:.0f} deg",
    "disturbances.atmosphere.model": lambda v: f"atmosphere {v}",
    "disturbances.air_jets.model": lambda v: f"jets model {v}",
    "disturbances.air_jets.fans_on": lambda v: ("fans " + ", ".join(v)) if v else "no fans",
    "thrusters.failed": lambda v: (", ".join(v) + " failed") if v else "no thruster failed",
    "cabin.ventilation_C_m_s": lambda v: f"ventilation {_num(v)} m/s",
    "host.attitude.euler321_deg": lambda v: f"attitude {_num(v)} deg",
}


def case_words(point: dict) -> str:
    """An envelope point in words: ``belly forward, tail to Earth, 200 km, 10.2 psi``."""
    att = {k.rsplit(".", 1)[1]: v for k, v in point.items() if k.startswith("host.attitude.")}
    if isinstance(point.get("host.attitude"), dict):
        att.update(point["host.attitude"])
    parts = []
    if {"forward_surface", "earth_surface"} <= att.keys():
        parts.append(attitude_words(att))
    for key, v in point.items():
        if key in ("host.attitude.forward_surface", "host.attitude.earth_surface", "host.attitude"):
            continue
        parts.append(WORDS[key](v) if key in WORDS else f"{key} = {_num(v)}")
    return ", ".join(parts) if parts else "the nominal case"


def _requirement_words(r, value) -> str:
    from ..sim.requirements import format_value

    return (
        f"{r.name} {format_value(value, r.unit)} (limit {r.sense} {format_value(r.limit, r.unit)})"
    )


def _shortfall(r, value) -> float:
    """How badly a value fails its limit, comparable across requirements (> 1 fails)."""
    if value is None or r.limit == 0:
        return math.inf if value else 0.0
    ratio = (r.limit / value if value > 0 else math.inf) if r.sense == ">=" else value / r.limit
    return ratio


@dataclass
class Explanation:
    """A verdict explained (module notes)."""

    ok: bool
    key: str
    name: str
    value: float
    limit: float
    unit: str
    basis: str  # "screened" or "confirmed"
    point: dict
    case: str  # the point in words
    cause: str
    consequences: list[str] = field(default_factory=list)
    sentence: str = ""  # the deciding requirement in words

    def headline(self) -> str:
        """The deciding requirement and where: ``authority margin ... 0.69 (limit >= 1) at ...``."""
        tail = f" at {self.case}" if self.point else ""
        return f"{'tightest' if self.ok else 'deciding'}: {self.sentence}{tail}"

    def to_dict(self) -> dict:
        return {**vars(self), "headline": self.headline()}


def deciding(result):
    """(the RequirementResult, its value, its point, its basis) that decides ``result``."""
    gating = [r for r in result.requirements if r.gating]
    failing = [r for r in gating if not r.ok]
    screened = [
        r
        for r in failing
        if r.key in MARGIN_KEYS and r.screened is not None and r.screened < r.limit
    ]
    if screened:
        r = max(screened, key=lambda r: _shortfall(r, r.screened))
        return r, r.screened, r.screened_point, "screened"
    margins = [r for r in failing if r.key in MARGIN_KEYS]
    pool = margins or failing
    if pool:
        r = max(pool, key=lambda r: _shortfall(r, r.value))
        return r, r.value, r.point, r.basis
    finite = [r for r in gating if r.key in MARGIN_KEYS and r.value is not None]
    finite = [r for r in finite if math.isfinite(r.value)]
    if not finite:
        return None, None, {}, ""
    r = max(finite, key=lambda r: _shortfall(r, r.value))
    return r, r.value, r.point, r.basis


def explain(scenario, result) -> Explanation:
    """Explain a :class:`~middeck.verification.VerifyResult` of ``scenario``."""
    r, value, point, basis = deciding(result)
    ok = result.ok
    if r is None:
        words = result.headline()
        return Explanation(ok, "", "", math.nan, math.nan, "", "", {}, "", "", [], words)
    point = dict(point or {})
    others = [x for x in result.requirements if x.gating and not x.ok and x is not r]
    consequences = [_requirement_words(x, x.value) for x in others if x.key not in MARGIN_KEYS]
    margins = [x for x in others if x.key in MARGIN_KEYS]
    if margins:
        names = ", ".join(x.name.replace("authority margin, ", "") for x in margins)
        consequences.append(
            f"{len(margins)} more authority margin{'s' * (len(margins) > 1)} below the limit "
            f"({names})"
        )
    sentence = _requirement_words(r, value)
    if basis == "screened":
        sentence = sentence.replace(" (limit", " screened at home (limit", 1)
    cause = _cause(scenario, result, r, point)
    return Explanation(
        ok, r.key, r.name, value, r.limit, r.unit, basis, point, case_words(point), cause,
        consequences, sentence,
    )  # fmt: skip


def _cause(scenario, result, r, point: dict) -> str:
    """The cause sentence (module notes)."""
    env = result.envelope_spec
    base = scenario.model_copy(update={"envelope": None, "design": None})
    dt = env.screen_dt_s if env is not None else 1.0
    fans = env.subset.options if env is not None and env.subset else ()
    screen = Screen(base, dt, fans)
    vals, peaks, case = screen.values(point)
    flyer = scenario.freeflyer.name
    s = screen.scenario(point)
    ratio = s.cabin.density / s.cabin.reference_density_kg_m3
    if r.key == "runaway_energy":
        run = case.runaway
        return (
            f"With every working thruster stuck full on in the worst combination, {flyer} is "
            f"pushed with {run['max_net_force_N'] * 1e3:.3g} mN and reaches the wall "
            f"{run['distance_m']:g} m away at {run['impact_speed_m_s']:.3g} m/s: "
            f"{run['impact_energy_J']:.3g} J against the {run['limit_J']:g} J allowed "
            "(requirement 4 of the thesis); the thrust that holds station is more than a "
            "runaway may carry."
        )
    if r.key in AXIS_KEYS:
        a = AXIS_KEYS.index(r.key)
    else:  # the worst direction: told by the axis it is worst along
        a = int(np.argmin([vals[k] for k in AXIS_KEYS]))
    pk = peaks[a]
    if pk.peak <= 0:
        return f"Nothing pushes {flyer} along that axis at {case_words(point)}."
    per_source = screen.host_sources(point)[pk.time_index, :, a] * pk.sign
    parts = [(src.SOURCES[i].label.replace(" (apparent)", ""), float(v)) for i, v in
             enumerate(per_source)]  # fmt: skip
    parts.append(("the cabin air's jets and drag", pk.peak - float(per_source.sum())))
    shares = sorted([x for x in parts if x[1] > SHARE * pk.peak], key=lambda x: -x[1])
    against = sorted([x for x in parts if x[1] < -SHARE * pk.peak], key=lambda x: x[1])
    torque = a >= 3
    unit, scale = ("mN m", 1e3) if torque else ("mN", 1e3)
    axis = "xyz"[a % 3]
    sign = "+" if pk.sign > 0 else "-"
    items = [f"{n} ({v * scale:.3g} {unit})" for n, v in shares]
    named = (", ".join(items[:-1]) + " and " + items[-1]) if len(items) > 1 else "".join(items)
    named = named or "many small sources"
    offset = ", ".join(f"{n} ({-v * scale:.3g} {unit} the other way)" for n, v in against)
    what = f"turn {flyer} about" if torque else f"push {flyer} along"
    t = pk.time_index * dt
    density = (
        f"; the thrusters' force scales with the cabin air's density, {ratio:.0%} of the "
        "reference there"
        if ratio < 0.99
        else ""
    )
    kind = "torque" if torque else "thrust"
    where = f"At {case_words(point)}" if point else "In the nominal case"
    return (
        f"{where}, {named} {what} {sign}{axis}"
        + (f", partly offset by {offset}," if offset else "")
        + f" with {pk.peak * scale:.3g} {unit} "
        f"at t = {t:g} s, against {case.authority[a] * scale:.3g} {unit} of {kind} "
        f"{'about' if torque else 'along'} {axis}{density}."
    )
