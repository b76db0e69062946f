"""The worst-case search over an envelope, on the screening model.

* The host-side discrete dimensions (attitudes, the atmosphere model, ...) are enumerated; for
  each combination the host-side continuous dimensions (altitude, time of day, attitude angles,
  ...) are searched with scipy's ``differential_evolution`` on the smallest normalised slack of
  the screened requirements, and every evaluation is kept.
* At each host point the free-flyer side is cheap (the host's part is computed once): its
  discrete dimensions (jet model, failed nozzle, ...) are enumerated and its continuous ones
  (cabin pressure, ventilation speed, ...) are taken on a grid that includes both ends; the
  fans' subset is exact per requirement (:func:`middeck.verification.screen.worst_peaks`).
* Each requirement's worst evaluation is then polished by a bounded local search (Powell) over
  every continuous coordinate.

The result is a list of candidates per requirement, best (worst for the design) first, which
:mod:`middeck.verification.confirm` runs in closed loop.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..scenario.schema import Scenario
from .envelope import Envelope
from .screen import AXIS_KEYS, Screen, directional_margin, wrench_at

SCREENED = (*AXIS_KEYS, "runaway_energy")
"""Requirements the screening model evaluates."""

INNER_GRID = 3
"""Points per free-flyer-side continuous coordinate at each host point (both ends included)."""

POLISH_SLACK = 10.0
"""Requirements whose screened worst is within this factor of its limit get the longer polish."""


@dataclass
class Candidate:
    """One envelope point, with the screened value of the requirement it was kept for."""

    requirement: str
    value: float
    x: np.ndarray
    outer: tuple
    inner: tuple
    fans: tuple | None
    direction: float | None = None
    overrides: dict = field(default_factory=dict)

    def snap(self, bounds) -> None:
        """Round the coordinates to 1e-5 of each dimension's span (clean --set lines)."""
        for j, (lo, hi) in enumerate(bounds):
            step = (hi - lo) * 1e-5
            if step > 0:
                self.x[j] = min(max(lo + round((self.x[j] - lo) / step) * step, lo), hi)
                self.x[j] = float(f"{self.x[j]:.10g}")

    def identity(self, bounds) -> tuple:
        span = [max(hi - lo, 1e-12) for lo, hi in bounds]
        grid = tuple(
            round(float((v - lo) / s), 3)
            for v, (lo, _), s in zip(self.x, bounds, span, strict=True)
        )
        return (self.outer, self.inner, self.fans, grid)


@dataclass
class SearchResult:
    """What the search found: each requirement's candidates (worst first), every evaluation as
    ``(requirement, value, x, outer, inner, fans)``, and per evaluated point ``(x, outer,
    inner, loads)`` with :meth:`~middeck.verification.screen.Screen.loads` (6, 2)."""

    candidates: dict[str, list[Candidate]]
    records: list[tuple]
    evaluations: int
    screen: Screen
    loads: list[tuple] = field(default_factory=list)


def _slack(key: str, value: float, scenario: Scenario) -> float:
    req = scenario.requirements
    if key == "runaway_energy":
        return math.inf if value <= 0 else req.impact_energy_limit_J / value
    return value / req.min_margin


def _worse(key: str, a: float, b: float) -> bool:
    """True when a is worse for the design than b."""
    return a > b if key == "runaway_energy" else a < b


def search(
    base: Scenario, env: Envelope, progress: Callable[[str], None] | None = None
) -> SearchResult:
    """Search the envelope for each screened requirement's worst points."""
    from scipy.optimize import differential_evolution, minimize

    screen = Screen(base, env.screen_dt_s, env.subset.options if env.subset else ())
    cont = env.continuous
    bounds = env.bounds
    slots = []  # (start, width, host_side) of each continuous dimension in x
    i = 0
    for d in cont:
        slots.append((i, d.width, d.host_side))
        i += d.width
    host_idx = [j for s0, w, h in slots if h for j in range(s0, s0 + w)]
    flyer_idx = [j for s0, w, h in slots if not h for j in range(s0, s0 + w)]
    flyer_grid = list(
        itertools.product(*(np.linspace(bounds[j][0], bounds[j][1], INNER_GRID) for j in flyer_idx))
    )
    inner_combos = env.combos(host_side=False)
    records: list[tuple] = []  # (key, value, x, outer, inner, fans)
    subset = env.subset is not None

    def assemble(xh, xf) -> np.ndarray:
        x = np.empty(len(bounds))
        x[host_idx] = xh
        x[flyer_idx] = xf
        return x

    loads: list[tuple] = []  # (x, outer, inner, loads (6, 2)) per evaluated point

    def evaluate(x, outer, inner) -> tuple[dict, list]:
        ov = env.point_overrides(x, outer, inner)
        vals, peaks, _ = screen.values(ov)
        loads.append((np.array(x, dtype=float), outer, inner, screen.loads(ov)))
        return vals, peaks

    def record(x, outer, inner, vals, peaks):
        for k, key in enumerate(SCREENED):
            fans = (peaks[k].fans if k < 6 else ()) if subset else None
            records.append((key, vals[key], x.copy(), outer, inner, fans))

    def host_objective(xh, outer, key=None):
        """The smallest slack over the free-flyer side at a host point: of every screened
        requirement (key None), or of one."""
        worst = math.inf
        for xf in flyer_grid:
            x = assemble(xh, xf)
            for inner in inner_combos:
                vals, peaks = evaluate(x, outer, inner)
                record(x, outer, inner, vals, peaks)
                keys = SCREENED if key is None else (key,)
                worst = min(worst, min(_slack(k, vals[k], base) for k in keys))
        return worst if math.isfinite(worst) else 1e12

    def evolve(outer, key=None, init="sobol", maxiter=env.maxiter):
        differential_evolution(
            host_objective,
            [bounds[j] for j in host_idx],
            args=(outer, key),
            popsize=env.popsize,
            maxiter=maxiter,
            seed=env.search_seed,
            polish=False,
            tol=1e-3,
            init=init,
        )

    # 1. every host-side combination, on the smallest slack of all screened requirements
    outer_combos = env.combos(host_side=True)
    for n, outer in enumerate(outer_combos):
        if host_idx:
            evolve(outer)
        else:
            host_objective(np.zeros(0), outer)
        if progress:
            progress(f"screening {n + 1}/{len(outer_combos)}")

    def best_records():
        best: dict[str, tuple] = {}
        for rec in records:
            if rec[0] not in best or _worse(rec[0], rec[1], best[rec[0]][1]):
                best[rec[0]] = rec
        return best

    # 2. each requirement on its own, in the host combination of its worst point so far, from
    #    a population of its best points (a requirement that is not the tightest one would
    #    otherwise only see the points the tightest one's search visited)
    if host_idx:
        n_pop = max(5, env.popsize * len(host_idx))
        for key, rec in best_records().items():
            if not math.isfinite(rec[1]):
                continue
            mine = sorted(
                (r for r in records if r[0] == key and r[3] == rec[3]),
                key=lambda r: -r[1] if key == "runaway_energy" else r[1],
            )
            pop, seen = [], set()
            for r in mine:
                xh = tuple(np.round(r[2][host_idx], 12))
                if xh not in seen:
                    seen.add(xh)
                    pop.append(np.asarray(xh))
                if len(pop) >= n_pop:
                    break
            if len(pop) >= 5:
                evolve(rec[3], key, init=np.array(pop), maxiter=max(2, env.maxiter // 3))
        if progress:
            progress("screening each requirement")

    # 3. each requirement's worst evaluation, polished over every continuous coordinate
    if bounds:
        lo = np.array([b[0] for b in bounds])
        hi = np.array([b[1] for b in bounds])
        for key, (_, value, x0, outer, inner, _) in best_records().items():
            if not math.isfinite(value):
                continue
            near = _slack(key, value, base) <= POLISH_SLACK

            def f(x, key=key, outer=outer, inner=inner):
                x = np.clip(x, lo, hi)
                vals, peaks = evaluate(x, outer, inner)
                record(x, outer, inner, vals, peaks)
                v = vals[key]
                return -v if key == "runaway_energy" else (v if math.isfinite(v) else 1e12)

            minimize(
                f,
                x0,
                method="Powell",
                bounds=list(bounds),
                options={
                    "maxfev": (30 + 20 * len(bounds)) if near else 20 + 15 * len(bounds),
                    "xtol": 1e-4,
                    "ftol": 1e-5,
                },
            )
        if progress:
            progress("polishing")

    def pick(rows, requirement, value_of) -> list[Candidate]:
        """The first ``confirm`` distinct points of ``rows`` (worst first), snapped."""
        picked, seen = [], set()
        for r in rows:
            c = Candidate(requirement, value_of(r), r[2].copy(), r[3], r[4], r[5])
            c.snap(bounds)
            ident = c.identity(bounds)
            if ident in seen:
                continue
            seen.add(ident)
            c.overrides = env.point_overrides(c.x, c.outer, c.inner, c.fans)
            picked.append(c)
            if len(picked) >= env.confirm:
                break
        return picked

    candidates = {}
    for key in SCREENED:
        rows = sorted(
            (r for r in records if r[0] == key),
            key=lambda r: -r[1] if key == "runaway_energy" else r[1],
        )
        candidates[key] = pick(rows, key, lambda r: r[1])
    # the direction: the largest multiple of the worst disturbance the allocation can cancel,
    # at each axis candidate's worst instant with its fans
    for key in AXIS_KEYS:
        for c in candidates[key]:
            ov = env.point_overrides(c.x, c.outer, c.inner)
            vals, peaks, case = screen.values(ov)
            _, _, (b, lo_f, hi_f) = screen.authority(ov, screen.scenario(ov))
            w = wrench_at(case, peaks[AXIS_KEYS.index(key)])
            c.direction = directional_margin(b, lo_f, hi_f, w)
    direction = sorted((c for key in AXIS_KEYS for c in candidates[key]), key=lambda c: c.direction)
    candidates["margin_direction"] = [
        Candidate(
            "margin_direction", c.direction, c.x, c.outer, c.inner, c.fans, c.direction, c.overrides
        )
        for c in direction[: env.confirm]
    ]
    # the most disturbed points for the closed-loop-only requirements
    by_point: dict[tuple, list] = {}
    for r in records:
        by_point.setdefault((r[3], r[4], tuple(np.round(r[2], 9))), []).append(r)
    worst_slack = {
        pid: (min(_slack(r[0], r[1], base) for r in rows), rows) for pid, rows in by_point.items()
    }
    ordered = sorted(worst_slack.values(), key=lambda v: v[0])
    tightest = [min(rows, key=lambda r: _slack(r[0], r[1], base)) for _, rows in ordered]
    candidates["disturbed"] = pick(tightest, "disturbed", lambda r: _slack(r[0], r[1], base))
    return SearchResult(candidates, records, screen.evaluations, screen, loads)
