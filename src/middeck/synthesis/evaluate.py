"""A design judged on the screening model: its objective and its constraints at envelope points.

For a design (the base scenario with the design's overrides) and a set of envelope points, every
gating screened requirement becomes a normalised slack ``g >= 0``: at each point each axis's
authority margin ``m / (min_margin (1 + tau)) - 1`` (``tau`` the tightening a failed
confirmation added to that point), the margin along the worst disturbance likewise, and the
runaway energy ``1 - E / E_limit``; once per design the least cooling flow against its limit and,
with reaction wheels, the dumping margins against theirs. The host's part of every point is
computed once whatever the design (the screening model keys it by what it reads), so a design
costs its authority and its jets only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import params
from ..scenario.errors import ScenarioError
from ..scenario.schema import Scenario
from ..verification.screen import AXIS_KEYS, Screen, directional_margin, wrench_at
from .spec import DesignSpec, with_design


@dataclass
class Point:
    """An envelope point the design must pass: its overrides, why it was added, its tightening."""

    overrides: dict
    reason: str = ""
    tighten: float = 0.0

    @property
    def ident(self) -> str:
        import json

        return json.dumps(self.overrides, sort_keys=True, default=str)


@dataclass
class Judged:
    """One design judged on a set of points."""

    design: dict  # {variable: value}
    overrides: dict  # the scenario overrides
    objective: float  # the weighted objective
    terms: dict  # each objective term
    slacks: np.ndarray  # (K,) normalised slack of every constraint (>= 0 passes)
    labels: list  # (K,) what each slack is: (requirement, point index or None)
    values: dict = field(default_factory=dict)  # requirement -> worst screened value
    error: str = ""  # a design the schema refuses

    @property
    def worst(self) -> float:
        return float(self.slacks.min()) if self.slacks.size else math.inf

    @property
    def feasible(self) -> bool:
        return not self.error and self.worst >= 0.0


def objective_terms(s: Scenario) -> dict:
    """The quantities a design may minimise (:data:`~middeck.synthesis.spec.OBJECTIVES`), at the
    reference cabin pressure: ``thrust`` [N] the thrusters' summed full-on force, ``power`` [W]
    the air system's electrical power with every valve at neutral, ``nozzle_area`` [m^2] the air
    system's total fully open nozzle area (the last two with the plenum model)."""
    ref = s.with_overrides({"cabin.pressure_psi": s.cabin.reference_pressure_psi})
    ts = params.thruster_set(ref)
    out = {"thrust": float(np.sum(np.abs(ts.hi)))}
    if s.thrusters.model == "plenum":
        lim = params.plenum_limits(ref)
        out["power"] = float(np.sum(lim["neutral"].electrical_power))
        out["nozzle_area"] = float(np.sum(lim["params"].nozzle_area))
    return out


class Evaluator:
    """Judges designs of one base scenario on the screening model (cached per design)."""

    def __init__(self, base: Scenario, spec: DesignSpec, dt_s: float, optional_fans: tuple):
        self.base = base.model_copy(update={"envelope": None, "design": None})
        self.spec = spec
        self.dt = dt_s
        self.optional_fans = tuple(optional_fans)
        req = self.base.requirements
        self.min_margin = spec.settings.get("min_margin", req.min_margin)
        self._cache: dict = {}
        self.judged = 0

    def scenario(self, overrides: dict) -> Scenario:
        return with_design(self.base, overrides)

    def judge(self, x_cont, combo, points: list[Point]) -> Judged:
        """The design's objective and slacks at ``points`` (a design the schema refuses is
        judged infeasible, with its message)."""
        ov = self.spec.overrides(x_cont, combo)
        design = self.spec.describe(x_cont, combo)
        key = (tuple(np.round(np.asarray(x_cont, dtype=float), 12)), tuple(combo))
        try:
            s, screen, terms = self._design(key, ov)
        except ScenarioError as exc:
            return Judged(design, ov, math.inf, {}, np.array([-math.inf]), [("schema", None)],
                          error=f"{exc.key}: {exc.message}")  # fmt: skip
        self.judged += 1
        objective = sum(w * terms[n] for n, w in self.spec.objective.items())
        slacks, labels, values = [], [], {}
        limit_e = s.requirements.impact_energy_limit_J
        for i, p in enumerate(points):
            vals, peaks, case = screen.values(p.overrides)
            need = self.min_margin * (1.0 + p.tighten)
            for k in AXIS_KEYS:
                m = vals[k]
                slacks.append(min(m / need - 1.0, 1e6))
                labels.append((k, i))
                values[k] = min(values.get(k, math.inf), m)
            _, _, (b, lo, hi) = screen.authority(p.overrides, screen.scenario(p.overrides))
            direction = min(
                (directional_margin(b, lo, hi, wrench_at(case, ax)) for ax in peaks if ax.peak > 0),
                default=math.inf,
            )
            slacks.append(min(direction / need - 1.0, 1e6))
            labels.append(("margin_direction", i))
            values["margin_direction"] = min(values.get("margin_direction", math.inf), direction)
            energy = vals["runaway_energy"]
            slacks.append(1.0 - energy / limit_e)
            labels.append(("runaway_energy", i))
            values["runaway_energy"] = max(values.get("runaway_energy", 0.0), energy)
        for name, slack in self._static(s, screen, points):
            slacks.append(slack)
            labels.append((name, None))
        return Judged(design, ov, objective, terms, np.array(slacks), labels, values)

    def _design(self, key, overrides):
        got = self._cache.get(key)
        if got is None:
            s = self.scenario(overrides)
            screen = Screen(s, self.dt, self.optional_fans)
            got = (s, screen, objective_terms(s))
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = got
        return got

    def _static(self, s: Scenario, screen: Screen, points) -> list[tuple[str, float]]:
        """The requirements a design meets or not whatever the point: cooling, dumping."""
        from ..sim import requirements as rq

        out = []
        air = rq.air_system(s)
        if air is not None and air["limit_m3_s"] is not None:
            out.append(("cooling_flow", air["min_cooling_flow_m3_s"] / air["limit_m3_s"] - 1.0))
        if s.wheels.enabled:
            peak = np.zeros(3)
            for p in points:
                peak = np.maximum(peak, screen.loads(p.overrides)[3:].max(axis=1))
            ratio = params.density_ratio(s)
            budget = params.wheel_budget(s, peak * ratio)
            lim = s.wheels.requirements.min_dumping_margin
            for j, a in enumerate("xyz"):
                m = budget["margin_D"][j]
                if math.isfinite(m):
                    out.append((f"dumping_margin_{a}", m / lim - 1.0))
        return out
