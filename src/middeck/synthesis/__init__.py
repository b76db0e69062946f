"""``middeck design``: from a verdict to a design (docs/design_synthesis.md).

* :mod:`~middeck.synthesis.spec`: the ``[design]`` table (variables, objective, settings).
* :mod:`~middeck.synthesis.window`: the thrust window the envelope sets, per axis.
* :mod:`~middeck.synthesis.evaluate`: a design's objective and constraints on the screening
  model, at a set of envelope points.
* :mod:`~middeck.synthesis.optimise`: the inner problem (SLSQP, enumeration, differential
  evolution) of the outer approximation that :func:`design` drives.
* :mod:`~middeck.synthesis.region`: the operating region of hardware that cannot change.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..scenario.schema import Scenario
from ..verification import envelope as ev_mod
from ..verification import set_lines
from ..verification.envelope import Envelope, EnvelopeError
from ..verification.search import SCREENED, search
from . import spec as spec_mod
from .evaluate import Evaluator, Judged, Point
from .optimise import solve
from .spec import DesignError, DesignSpec, with_design
from .window import Row, thrust_window, window_text

__all__ = ["DesignError", "DesignResult", "design"]

EXIT_OK, EXIT_FAIL, EXIT_FAULT = 0, 1, 3

CLOSED_LOOP_ONLY = ("peak_speed", "hold_rms", "station_kept")
"""Requirements that only the closed loop measures (they enter as confirmed constraints)."""


@dataclass
class Iteration:
    """One step of the outer approximation."""

    design: dict
    objective: float
    worst_slack: float  # on the points so far
    added: list  # the points the search (or the confirmation) added, with why
    evaluations: int  # screened cases of its envelope search
    note: str = ""


@dataclass
class DesignResult:
    """What ``middeck design`` found."""

    scenario: str
    envelope: str
    spec: DesignSpec
    window: list[Row]
    present: Judged
    found: Judged
    iterations: list[Iteration]
    converged: str  # why the loop stopped
    verify: object = None  # the final design's VerifyResult (None without confirmation)
    sensitivities: dict = field(
        default_factory=dict
    )  # binding requirement -> d objective / d limit
    binding: list = field(default_factory=list)
    host_propagations: int = 0
    seconds: dict = field(default_factory=dict)
    candidates: list = field(default_factory=list)  # every judged design
    fault: str = ""

    @property
    def ok(self) -> bool:
        if self.fault or not self.found.feasible:
            return False
        return self.verify is None or self.verify.ok

    @property
    def exit_code(self) -> int:
        if self.fault:
            return EXIT_FAULT
        return EXIT_OK if self.ok else EXIT_FAIL

    def set_lines(self) -> list[str]:
        """The ``--set`` options that apply the design to the input scenario."""
        return set_lines(self.found.overrides)

    def failing(self) -> list[str]:
        """What still fails at the design found (screened constraints, then the closed loop)."""
        out = sorted({lab[0] for lab, s in zip(self.found.labels, self.found.slacks, strict=True)
                      if s < 0})  # fmt: skip
        if self.verify is not None:
            out += [r.key for r in self.verify.requirements if r.gating and not r.ok]
        return sorted(set(out))

    def headline(self) -> str:
        if self.fault:
            return f"FAULT: {self.fault}"
        obj = ", ".join(self.spec.objective)
        if self.ok:
            return (
                f"DESIGN FOUND: {obj} {self.found.objective:.4g} (present "
                f"{self.present.objective:.4g}); it passes the envelope"
                + (" in closed loop" if self.verify is not None else " (screened)")
            )
        return (
            f"NO DESIGN within the bounds passes: the least violating ({obj} "
            f"{self.found.objective:.4g}) still fails "
            f"{', '.join(self.failing()) or 'a requirement'}"
        )

    def text(self) -> list[str]:
        lines = [f"design {self.scenario} over {self.envelope}"]
        lines += window_text(self.window)
        lines.append("design variables: present -> found")
        for v in self.spec.variables:
            was = self.present.design[v.name]
            now = self.found.design[v.name]
            keys = ", ".join(v.keys[:3]) + (" ..." if len(v.keys) > 3 else "")
            lines.append(f"  {v.name:<20} {_fmt(was):>12} -> {_fmt(now):<12} ({keys})")
        for n in self.spec.objective:
            lines.append(
                f"objective {n}: {self.present.terms.get(n, math.nan):.4g} -> "
                f"{self.found.terms.get(n, math.nan):.4g}"
            )
        lines.append("worst screened values at the design found:")
        for k, v in sorted(self.found.values.items()):
            lines.append(f"  {k:<22} {v:.4g}")
        if self.verify is not None:
            lines.append(f"closed-loop verdict: {self.verify.headline()}")
        if self.binding:
            lines.append("binding: " + ", ".join(self.binding))
        for k, d in self.sensitivities.items():
            lines.append(f"  objective per unit of the {k} limit: {d:+.4g}")
        for it_n, it in enumerate(self.iterations, 1):
            lines.append(
                f"  iteration {it_n}: objective {it.objective:.4g}, worst slack "
                f"{it.worst_slack:+.3g}, {len(it.added)} points added"
                + (f"; {it.note}" if it.note else "")
            )
        lines.append(f"  stopped: {self.converged}; host propagations {self.host_propagations}")
        lines.append("apply it: " + " ".join(self.set_lines()))
        lines.append(self.headline())
        return lines

    def to_dict(self) -> dict:
        from .._version import __version__

        def num(v):
            return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v

        def judged(j: Judged) -> dict:
            return {
                "design": {k: _plain(v) for k, v in j.design.items()},
                "overrides": {k: _plain(v) for k, v in j.overrides.items()},
                "objective": num(float(j.objective)),
                "terms": {k: num(float(v)) for k, v in j.terms.items()},
                "worst_slack": num(float(j.worst)),
                "values": {k: num(float(v)) for k, v in j.values.items()},
                "error": j.error or None,
            }

        return {
            "kind": "design",
            "scenario": self.scenario,
            "envelope": self.envelope,
            "ok": self.ok,
            "exit_code": self.exit_code,
            "headline": self.headline(),
            "objective": self.spec.objective,
            "variables": [
                {
                    "name": v.name,
                    "keys": list(v.keys),
                    "kind": v.kind,
                    "low": v.low,
                    "high": v.high,
                    "values": [_plain(x) for x in v.values],
                    "scale": v.scale,
                }
                for v in self.spec.variables
            ],  # fmt: skip
            "window": [r.to_dict() for r in self.window],
            "present": judged(self.present),
            "found": judged(self.found),
            "set_lines": self.set_lines(),
            "failing": self.failing(),
            "binding": self.binding,
            "sensitivities": {k: num(v) for k, v in self.sensitivities.items()},
            "iterations": [
                {
                    "design": {k: _plain(v) for k, v in it.design.items()},
                    "objective": num(float(it.objective)),
                    "worst_slack": num(float(it.worst_slack)),
                    "added": it.added,
                    "evaluations": it.evaluations,
                    "note": it.note,
                }
                for it in self.iterations
            ],  # fmt: skip
            "converged": self.converged,
            "verify": None if self.verify is None else self.verify.to_dict(),
            "host_propagations": self.host_propagations,
            "seconds": self.seconds,
            "provenance": {
                "middeck_version": __version__,
                "seed": self.spec.seed,
                "search_seed": None,
            },
            "fault": self.fault or None,
        }

    def toml(self, extends: str) -> str:
        """A scenario that ``extends`` the input and applies the design (``design.toml``)."""
        from ..scenario.keys import apply_overrides
        from ..scenario.toml_out import dump_toml

        data: dict = {}
        full = with_design(_strip(self.found_base), self.found.overrides).to_dict()
        for key in self.found.overrides:
            head = key.split("[")[0]  # a list's element: write the whole list
            data = apply_overrides(data, {head: _lookup(full, head)})
        if "host.cabin_anchor_structural_in" not in self.found.overrides and any(
            k in spec_mod.HOME_KEYS for k in self.found.overrides
        ):
            data = apply_overrides(
                data,
                {"host.cabin_anchor_structural_in": full["host"]["cabin_anchor_structural_in"]},
            )
        header = (
            f"# written by middeck design: {self.headline()}\n"
            f"extends = {json.dumps(extends)}\n"
            f"name = {json.dumps(self.scenario + '-design')}\n"
        )
        return header + dump_toml(data)

    found_base: Scenario | None = None


def _strip(s: Scenario) -> Scenario:
    return s.model_copy(update={"envelope": None, "design": None})


def _lookup(data: dict, dotted: str):
    node = data
    for part in dotted.split("."):
        node = node[part]
    return node


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _initial_points(result) -> list[Point]:
    out: dict[str, Point] = {}
    for key, cands in result.candidates.items():
        for c in cands:
            p = Point(dict(c.overrides), key)
            out.setdefault(p.ident, p)
    return list(out.values())


def _violations(result, scenario: Scenario, min_margin: float, tol: float) -> list[Point]:
    """The search's candidates that violate a screened requirement beyond the tolerance."""
    req = scenario.requirements
    out = []
    for key in (*SCREENED, "margin_direction"):
        for c in result.candidates.get(key, []):
            v = c.value
            if key == "runaway_energy":
                bad = v > req.impact_energy_limit_J * (1.0 + tol)
            else:
                bad = v < min_margin * (1.0 - tol)
            if bad:
                out.append(Point(dict(c.overrides), key))
    return out


def _host_count() -> int:
    from ..verification import screen

    return screen.HOST_PROPAGATIONS


def design(
    scenario: Scenario,
    spec: DesignSpec | dict | None = None,
    envelope: Envelope | dict | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    progress: Callable[[str], None] | None = None,
    confirm: bool = True,
) -> DesignResult:
    """The cheapest design that passes the whole envelope (module notes of
    :mod:`~middeck.synthesis.optimise`).

    Parameters
    ----------
    scenario : the present design, with its ``[envelope]`` and ``[design]`` (or give them).
    spec : a :class:`DesignSpec`, a design table (dict), or None for the scenario's own.
    envelope : an :class:`Envelope`, an envelope table (dict), or None for the scenario's own.
    workers, scheduler : where the closed-loop confirmation runs (see :func:`middeck.verify`).
    confirm : fly the design found in closed loop (``middeck verify``).

    Raises
    ------
    DesignError or EnvelopeError for a problem that cannot be solved (one line naming the key).
    """
    t0 = time.perf_counter()
    say = progress or (lambda _msg: None)
    if envelope is None:
        env = ev_mod.of_scenario(scenario)
        if env is None:
            raise EnvelopeError("envelope", "the scenario has no [envelope]; give one")
    elif isinstance(envelope, dict):
        env = ev_mod.parse(envelope, scenario)
    else:
        env = envelope
    if spec is None:
        spec = spec_mod.of_scenario(scenario)
        if spec is None:
            raise DesignError("design", "the scenario has no [design]; give one (--design FILE)")
    elif isinstance(spec, dict):
        spec = spec_mod.parse(spec, scenario)
    base = _strip(scenario)
    hosts0 = _host_count()
    min_margin = spec.settings.get("min_margin", base.requirements.min_margin)
    say("searching the envelope at the present design")
    first = search(base, env)
    window = thrust_window(base, env, first, min_margin)
    fans = env.subset.options if env.subset else ()
    ev = Evaluator(base, spec, env.screen_dt_s, fans)
    points = _initial_points(first)
    present_x = [float(v.present()) if v.present() is not None else v.low for v in spec.continuous]
    present_combo = tuple(
        list(v.values).index(v.present()) if v.present() in v.values else 0 for v in spec.discrete
    )
    present = ev.judge(present_x, present_combo, points)
    iterations: list[Iteration] = []
    previous = None
    verdict = None
    converged = f"the iteration cap ({spec.max_iterations} envelope searches)"
    sol = None
    last_objective = None
    for _ in range(spec.max_iterations):
        say(f"optimising on {len(points)} envelope points")
        sol = solve(ev, points, previous)
        j = sol.judged
        if not j.feasible:
            note = "no design within the bounds passes these points"
            iterations.append(Iteration(j.design, j.objective, j.worst, [], 0, note))
            converged = "no design within the bounds passes the points found so far"
            break
        s_x = with_design(base, j.overrides)
        say(f"searching the envelope at {json.dumps(j.design, default=str)}")
        res = search(s_x, env)
        new = [p for p in _violations(res, s_x, min_margin, spec.tolerance)
               if p.ident not in {q.ident for q in points}]  # fmt: skip
        iterations.append(Iteration(j.design, j.objective, j.worst,
                                    [{"overrides": p.overrides, "why": p.reason} for p in new],
                                    res.evaluations))  # fmt: skip
        moved = last_objective is None or abs(j.objective - last_objective) > spec.tolerance * max(
            abs(last_objective), 1e-300
        )
        last_objective = j.objective
        previous = sol.x
        if new:
            points.extend(new)
            continue
        if not confirm:
            converged = "the envelope search found no violation (screened; not confirmed)"
            break
        say("confirming the design in closed loop")
        from ..verification import verify

        verdict = verify(s_x, env, workers=workers, scheduler=scheduler)
        if verdict.fault:
            converged = "a confirmation run went non-finite"
            break
        failed = [r for r in verdict.requirements if r.gating and not r.ok]
        if not failed:
            converged = (
                "the envelope search found no violation and the closed loop confirmed it"
                + ("" if moved else "; the objective settled")
            )
            break
        added, done = [], set()
        for r in failed:  # a confirmed constraint: its point, its screened margins tightened
            p = Point(dict(r.point), r.key, tighten=spec.tighten)
            if p.ident in done:  # once a round per point, whichever requirements failed there
                continue
            done.add(p.ident)
            old = next((q for q in points if q.ident == p.ident), None)
            if old is not None:
                old.tighten += spec.tighten
                p = old
            else:
                points.append(p)
            added.append({"overrides": p.overrides, "why": f"{r.key} in closed loop",
                          "tighten": p.tighten})  # fmt: skip
        iterations[-1].added.extend(added)
        iterations[-1].note = (
            f"the closed loop failed {', '.join(r.key for r in failed)}: screened margins there "
            f"tightened by {spec.tighten:g}"
        )
        verdict = None
    found = sol.judged if sol is not None else present
    result = DesignResult(
        scenario.name,
        env.size_text(),
        spec,
        window,
        present,
        found,
        iterations,
        converged,
        verdict,
        host_propagations=_host_count() - hosts0,
        candidates=list(sol.tried) if sol is not None else [],
        found_base=base,
    )
    if verdict is not None and verdict.fault:
        result.fault = verdict.fault
    if found.feasible:
        result.binding = sorted({lab[0] for lab, s in zip(found.labels, found.slacks, strict=True)
                                 if s < 1e-4})  # fmt: skip
        result.sensitivities = _sensitivities(ev, points, found, result.binding, sol)
    result.seconds = {"total": round(time.perf_counter() - t0, 2)}
    return result


def _sensitivities(ev: Evaluator, points, found: Judged, binding, sol) -> dict:
    """How much the objective falls per unit of each binding limit: the inner problem solved
    again with that limit relaxed by 1 % (a margin's limit lowered, the energy limit raised)."""
    out = {}
    for key in binding:
        if key in ("schema",):
            continue
        relaxed = [Point(p.overrides, p.reason, p.tighten) for p in points]
        if key == "runaway_energy":
            factor = 1.01
            old = ev.base.requirements.impact_energy_limit_J
            base = ev.base.with_overrides({"requirements.impact_energy_limit_J": old * factor})
            unit = old * 0.01
        elif key.startswith(("margin_", "dumping_")) or key == "cooling_flow":
            if not key.startswith("margin_"):
                continue
            factor = 0.99
            old = ev.min_margin
            base = ev.base
            unit = -old * 0.01
        else:
            continue
        ev2 = Evaluator(base, ev.spec, ev.dt, ev.optional_fans)
        if key.startswith("margin_"):
            ev2.min_margin = ev.min_margin * factor
        again = solve(ev2, relaxed, sol.x)
        if again.judged.feasible:
            out[key] = (again.judged.objective - found.objective) / unit
    return out
