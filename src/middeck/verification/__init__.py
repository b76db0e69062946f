"""``middeck verify``: the worst case of every requirement over the operating envelope.

1. :mod:`~middeck.verification.envelope` turns the ``[envelope]`` table into dimensions and checks
   every corner against the schema.
2. :mod:`~middeck.verification.search` searches the screening model
   (:mod:`~middeck.verification.screen`: the disturbance at home, exact over the fans' subsets) for
   each requirement's worst points: enumeration of the discrete dimensions, differential
   evolution over the continuous ones, a local polish.
3. :mod:`~middeck.verification.confirm` flies the worst candidates of each requirement, the most
   disturbed points and the nominal case in closed loop, with several noise seeds, and the
   verdict takes the worst confirmed value of each requirement.

docs/verification.md explains the guarantees and the limits.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..scenario.schema import Scenario
from ..sim import requirements as rq
from . import confirm as cf
from . import envelope as ev
from .envelope import Envelope, EnvelopeError
from .search import SCREENED, search

__all__ = ["Envelope", "EnvelopeError", "VerifyResult", "verify"]

EXIT_OK, EXIT_FAIL, EXIT_FAULT = 0, 1, 3


@dataclass(frozen=True)
class Requirement:
    key: str
    name: str
    sense: str
    unit: str = ""
    gating: bool = True


def _requirements(scenario: Scenario, step: dict | None) -> list[Requirement]:
    out = []
    for kind in ("force", "torque"):
        prep = "along" if kind == "force" else "about"
        for a in "xyz":
            out.append(
                Requirement(f"margin_{kind}_{a}", f"authority margin, {kind} {prep} {a}", ">=")
            )
    out.append(
        Requirement("margin_direction", "authority margin along the worst disturbance", ">=")
    )
    out.append(Requirement("runaway_energy", "runaway impact energy", "<=", "J"))
    out.append(Requirement("peak_speed", "peak speed under control", "<=", "m/s"))
    out.append(Requirement("hold_rms", "hold error (RMS over the run)", "<=", "m"))
    out.append(Requirement("station_kept", "runs that left the cabin box (holds and steps)", "<="))
    if scenario.wheels.enabled:  # issue 17: the reaction wheels' requirements
        out.append(Requirement("wheel_speed", "wheel speed within its limit (peak / limit)", "<="))
        for a in "xyz":
            name = f"torque left for dumping, about {a}"
            out.append(Requirement(f"dumping_margin_{a}", name, ">="))
        gating = scenario.wheels.requirements.max_dump_time_s is not None
        out.append(Requirement("wheel_dump_time", "time to dump a full wheel", "<=", "s", gating))
    if step:
        axis, dist = next(iter(step.items()))
        out.append(
            Requirement(
                "step_settling", f"{dist:g} m step along {axis}: settling", "<=", "s", False
            )
        )
        out.append(
            Requirement(
                "step_overshoot", f"{dist:g} m step along {axis}: overshoot", "<=", "m", False
            )
        )
    return out


def _limit(req: Requirement, scenario: Scenario, step: dict | None) -> float:
    r = scenario.requirements
    if req.key.startswith("margin_"):
        return r.min_margin
    if req.key == "runaway_energy":
        return r.impact_energy_limit_J
    if req.key == "peak_speed":
        return rq.speed_limit(scenario)
    if req.key == "hold_rms":
        return r.hold_rms_error_m
    if req.key == "station_kept":
        return 0.0
    w = scenario.wheels.requirements
    if req.key == "wheel_speed":
        return 1.0
    if req.key.startswith("dumping_margin_"):
        return w.min_dumping_margin
    if req.key == "wheel_dump_time":
        return math.inf if w.max_dump_time_s is None else w.max_dump_time_s
    axis, dist = next(iter(step.items()))
    _, t_lim, over_lim = rq.step_limits(scenario, axis, dist)
    return t_lim if req.key == "step_settling" else over_lim


def _stop_words(fault: str) -> str:
    """``"stopped at t = 297.4 s (the free-flyer left the cabin box)"`` from a fault line."""
    import re

    m = re.search(r"stopped at t = (\S+) s: ([^;(]*)", fault)
    return f"stopped at t = {m.group(1)} s ({m.group(2).strip()})" if m else fault


DETERMINISTIC = (*SCREENED, "margin_direction")
"""Requirements that the deterministic disturbance sets, which the screening model evaluates: each
reports the worse of its screened and its confirmed worst (:func:`_never_better_than_screened`)."""


def _never_better_than_screened(r: RequirementResult) -> RequirementResult:
    """The requirement with the worse of its screened and confirmed worst as its value.

    A closed-loop run measures a margin only until it stops: one that leaves the cabin box early
    misses the disturbance's later growth, and its margin is better than the envelope's truth.
    The screening model sees the whole run at the same point, so the verdict takes the worse of
    the two (``basis`` says which) and keeps the confirmed value beside it.
    """
    if r.screened is None or not math.isfinite(r.screened):
        return r
    if r.value is None:
        worse = True
    else:
        worse = r.screened > r.value if r.sense == "<=" else r.screened < r.value
    if worse:
        r.value, r.point, r.seed, r.step, r.basis = (
            r.screened,
            r.screened_point,
            None,
            None,
            "screened",
        )
    return r


def set_lines(overrides: dict, seed: int | None = None, step: dict | None = None) -> list[str]:
    """The ``middeck run`` options that rerun a point (its seed and step, where they matter)."""
    out = []
    for k, v in overrides.items():
        text = json.dumps(v) if not isinstance(v, float) else repr(v)
        out.append(f"--set '{k}={text}'")
    if seed is not None:
        out.append(f"--seed {seed}")
    if step:
        out.append("--step " + ",".join(f"{a}={d:g}" for a, d in step.items()))
    return out


@dataclass
class RequirementResult:
    """One requirement over the envelope."""

    key: str
    name: str
    sense: str
    unit: str
    gating: bool
    limit: float
    value: float | None  # the worst confirmed value
    point: dict  # the overrides of the envelope point that gives it
    screened: float | None = None  # the worst screened value (screened requirements)
    screened_point: dict = field(default_factory=dict)
    nominal: float | None = None  # the nominal case's confirmed value
    seed: int | None = None  # the noise seed of the worst run
    step: dict | None = None  # the step of the worst run (a step requirement)
    where: str = ""  # where the value comes from, when not an envelope point (a sweep's run)
    basis: str = "confirmed"  # "confirmed" (closed loop) or "screened" (the screening model)
    confirmed: float | None = None  # the worst closed-loop value (when the basis is screened)
    confirmed_point: dict = field(default_factory=dict)
    cut_short: str = ""  # the fault line of the run that gave the confirmed value, if it stopped

    def rerun(self) -> list[str]:
        return set_lines(self.point, self.seed, self.step)

    def check(self) -> rq.Check:
        return rq.Check(
            self.key,
            self.name,
            self.value,
            self.limit,
            self.sense,
            self.unit,
            gating=self.gating,
            priority=1 if self.key == "station_kept" else 0,
            digits=4 if self.key == "wheel_speed" else 3,
        )

    @property
    def ok(self) -> bool:
        return self.check().ok

    def to_dict(self) -> dict:
        def num(v):
            return None if v is None or (isinstance(v, float) and math.isinf(v)) else v

        c = self.check()
        return {
            "key": self.key,
            "name": self.name,
            "value": num(self.value),
            "limit": num(self.limit),
            "sense": self.sense,
            "unit": self.unit,
            "ok": c.ok,
            "gating": self.gating,
            "slack": num(c.slack),
            "point": self.point,
            "seed": self.seed,
            "rerun": self.rerun(),
            "screened": num(self.screened),
            "screened_point": self.screened_point,
            "nominal": num(self.nominal),
            "basis": self.basis,
            "confirmed": num(self.confirmed),
            "confirmed_point": self.confirmed_point,
            "cut_short": self.cut_short if self.short else None,
        }

    @property
    def short(self) -> bool:
        """The confirmed value comes from a run that stopped before its end (a requirement that
        counts such runs, ``station_kept``, is not itself cut short)."""
        return bool(self.cut_short) and self.key != "station_kept"

    def basis_text(self) -> str:
        """Where the value comes from, when that needs saying ("" for a whole closed-loop run)."""
        fmt = rq.Check(self.key, self.name, self.confirmed, self.limit, self.sense, self.unit)
        if self.basis == "screened":
            conf = "none" if self.confirmed is None else fmt.value_text()
            short = " in a run cut short" if self.short else ""
            return f"screened at home over the whole run; the closed loop confirmed {conf}{short}"
        if self.short:
            return f"from a run cut short: its value up to the stop, {_stop_words(self.cut_short)}"
        return ""


@dataclass
class VerifyResult:
    """What ``middeck verify`` found: each requirement's worst case over the envelope."""

    scenario: str
    envelope: str
    requirements: list[RequirementResult]
    fault: str
    evaluations: int
    runs: int
    seconds: dict
    candidates: object = None  # an xarray Dataset of the points evaluated
    worst_path: tuple | None = None  # (label, r_FC_C (T, 3) [m], t (T,) [s]) of the deciding run
    search: object = None  # the SearchResult behind it (its points, for the thrust window)
    envelope_spec: object = None  # the parsed Envelope
    explanation: object = None  # why: the deciding requirement, its case and cause (explain.py)

    @property
    def ok(self) -> bool:
        return not self.fault and all(r.ok for r in self.requirements if r.gating)

    @property
    def exit_code(self) -> int:
        if self.fault:
            return EXIT_FAULT
        return EXIT_OK if self.ok else EXIT_FAIL

    @property
    def verdict(self) -> rq.Verdict:
        return rq.verdict([r.check() for r in self.requirements])

    def verdict_requirement(self) -> RequirementResult | None:
        """The requirement the verdict names: the failing one, or the tightest."""
        w = self.verdict.worst
        return next((r for r in self.requirements if w is not None and r.key == w.key), None)

    def headline(self) -> str:
        if self.fault:
            return f"FAULT: {self.fault}"
        return self.verdict.headline()

    def to_dict(self) -> dict:
        return {
            "scenario": self.scenario,
            "kind": "verify",
            "envelope": self.envelope,
            "ok": self.ok,
            "exit_code": self.exit_code,
            "headline": self.headline(),
            "fault": self.fault or None,
            "requirements": [r.to_dict() for r in self.requirements],
            "screening_evaluations": self.evaluations,
            "confirmation_runs": self.runs,
            "seconds": self.seconds,
            "explanation": None if self.explanation is None else self.explanation.to_dict(),
        }

    def text(self) -> str:
        lines = [f"verify {self.scenario} over {self.envelope}"]
        lines.append(
            f"  {self.evaluations} screened cases, {self.runs} closed-loop runs "
            f"({self.seconds.get('total', 0):.0f} s)"
        )
        for r in self.requirements:
            c = r.check()
            state = "ok" if c.ok else ("FAIL" if r.gating else "missed (design target)")
            flag = {"screened": "  [screened]"}.get(r.basis, "  [cut short]" if r.short else "")
            lines.append(
                f"  {r.name:<48} {c.value_text():>14}  limit {c.limit_text():<12} {state}{flag}"
            )
            if not c.ok or r is self.verdict_requirement():
                lines.append(f"      where: {' '.join(r.rerun()) or 'the nominal case'}")
                if r.basis_text():
                    lines.append(f"      ({r.basis_text()})")
        if self.explanation is not None and self.explanation.key:
            e = self.explanation
            lines.append(f"  {e.headline()}")
            lines.append(f"  why: {e.cause}")
            for c in e.consequences if not self.ok else ():
                lines.append(f"  and so: {c}")
        lines.append(self.headline())
        return "\n".join(lines)


def _candidates_dataset(points, values, result) -> object:
    import xarray as xr

    keys = sorted(
        {
            k
            for v in values
            for k, x in v.items()
            if x is None or (isinstance(x, int | float) and not isinstance(x, bool))
        }
    )
    data = {
        "overrides": (
            ("candidate",),
            np.array([json.dumps(p.overrides) for p in points], dtype=str),
        ),
        "picked_for": (("candidate",), np.array([",".join(p.reasons) for p in points], dtype=str)),
    }
    for k in keys:
        col = [v.get(k) for v in values]
        data[f"confirmed_{k}"] = (
            ("candidate",),
            np.array([np.nan if c is None else float(c) for c in col]),
        )
    recs = result.records
    data["screened_requirement"] = (("evaluation",), np.array([r[0] for r in recs], dtype=str))
    data["screened_value"] = (("evaluation",), np.array([float(r[1]) for r in recs]))
    data["screened_point"] = (
        ("evaluation",),
        np.array([json.dumps([np.asarray(r[2]).tolist(), r[3], r[4]]) for r in recs], dtype=str),
    )
    ds = xr.Dataset(data)
    ds.attrs["conventions"] = "values in the units of each requirement; inf margins as nan"
    return ds


def verify(
    scenario: Scenario,
    envelope: Envelope | dict | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> VerifyResult:
    """Search the operating envelope for each requirement's worst case and confirm it.

    Parameters
    ----------
    scenario : the design, with its ``[envelope]`` (or give ``envelope``).
    envelope : an :class:`Envelope`, an envelope table (dict), or None for the scenario's own.
    workers, scheduler : where the confirmation runs go: ``workers=1`` in this process, more on
        a local Dask cluster (default 2), or a running scheduler's address.
    progress : called with a short text after each phase.

    Raises
    ------
    EnvelopeError for an envelope that cannot be searched (one line naming the key).
    """
    t0 = time.perf_counter()
    if envelope is None:
        env = ev.of_scenario(scenario)
        if env is None:
            raise EnvelopeError("envelope", "the scenario has no [envelope]; give one")
    elif isinstance(envelope, dict):
        env = ev.parse(envelope, scenario)
    else:
        env = envelope
    from ..sim.run import parse_step

    step = parse_step(env.step) if env.step else None
    base = scenario.model_copy(update={"envelope": None})
    say = progress or (lambda _msg: None)
    result = search(base, env, progress=say)
    t_search = time.perf_counter() - t0

    # the points to fly: each requirement's candidates, the most disturbed, the nominal case
    points: dict[str, cf.Point] = {}

    def add(overrides: dict, reason: str) -> str:
        p = cf.Point(dict(overrides))
        points.setdefault(p.ident, p).reasons.append(reason)
        return p.ident

    nominal = add({}, "nominal")
    step_points = {nominal}
    for key, cands in result.candidates.items():
        for c in cands:
            ident = add(c.overrides, key)
            if key in ("disturbed", "margin_force_" + (next(iter(step)) if step else "x")):
                step_points.add(ident)
    plist = list(points.values())
    say(f"confirming {len(plist)} points")
    n_runs = len(plist) * env.seeds + len(step_points) * env.seeds * (1 if step else 0)
    cf.fly(base, plist, env.seeds, step, step_points, workers, scheduler)
    t_confirm = time.perf_counter() - t0 - t_search

    values = [cf.measured(p) if not p.error else {"fault": "", "left": ""} for p in plist]
    fault = ""
    for p, v in zip(plist, values, strict=True):
        if v.get("fault") and not fault:
            fault = f"{v['fault']} at {' '.join(set_lines(p.overrides)) or 'the nominal case'}"
    reqs = []
    for r in _requirements(base, step):
        worst = None
        for p, v in zip(plist, values, strict=True):
            if r.key not in v:
                continue
            limit = _limit(r, p.scenario or base, step)
            c = rq.Check(r.key, r.name, v[r.key], limit, r.sense, r.unit)
            if worst is None or c.slack < worst[0]:
                kind, stop = v.get(f"kind_{r.key}"), v.get(f"stop_{r.key}", "")
                worst = (c.slack, v[r.key], limit, p.overrides, v.get(f"seed_{r.key}"), kind, stop)
        screened, screened_point = None, {}
        if r.key in DETERMINISTIC:
            cands = result.candidates.get(r.key) or []
            if cands:
                screened, screened_point = cands[0].value, cands[0].overrides
        nom = values[plist.index(points[nominal])].get(r.key)
        if worst is None:
            worst = (0.0, None, _limit(r, base, step), {}, None, None, "")
        res = RequirementResult(
            r.key,
            r.name,
            r.sense,
            r.unit,
            r.gating,
            worst[2],
            worst[1],
            worst[3],
            screened,
            screened_point,
            nom,
            worst[4],
            step if worst[5] == "step" else None,
            confirmed=worst[1],
            confirmed_point=worst[3],
            cut_short=worst[6],
        )
        reqs.append(_never_better_than_screened(res))
    seconds = {
        "search": round(t_search, 2),
        "confirm": round(t_confirm, 2),
        "total": round(time.perf_counter() - t0, 2),
    }
    out = VerifyResult(
        scenario.name,
        env.size_text(),
        reqs,
        fault,
        result.evaluations,
        n_runs,
        seconds,
        _candidates_dataset(plist, values, result),
    )
    out.worst_path = _deciding_path(out, points, cf.RECORD_EVERY * base.simulation.dt_s)
    out.search = result
    out.envelope_spec = env
    if not fault:
        from .explain import explain

        out.explanation = explain(scenario, out)
    return out


def _deciding_path(result: VerifyResult, points: dict, dt_record: float):
    """The path of the run that gives the verdict's requirement its worst value, for figures."""
    r = result.verdict_requirement()
    if r is None:
        return None
    p = points.get(cf.Point(dict(r.point)).ident)
    if p is None:
        return None
    kind = "step" if r.step else "hold"
    for run_kind, seed, _, _, _, rec in p.runs:
        if run_kind == kind and (r.seed is None or seed == r.seed) and "position" in rec:
            pos = np.asarray(rec["position"])
            good = np.all(np.isfinite(pos), axis=-1)
            t = np.arange(len(pos)) * dt_record
            return ("envelope worst case", pos[good], t[good])
    return None


def _stderr_progress(quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None
    return lambda msg: print(f"verify: {msg}", file=sys.stderr, flush=True)
