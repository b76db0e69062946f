"""The cheapest design that passes the whole envelope: an outer approximation.

1. Start from the worst points of the present design (the envelope search's candidates of every
   screened requirement, and its most disturbed points).
2. **Inner problem**: minimise the objective over the design variables subject to every
   constraint at every point so far (:class:`~middeck.synthesis.evaluate.Evaluator`). Continuous
   variables by scipy's SLSQP from several starts (the present design, the middle and the
   corners of the box, the last solution); discrete ones (integer ranges, sets) by enumeration
   of their combinations (at most :data:`MAX_COMBOS`), else by ``differential_evolution`` with
   integrality on a penalised objective, seeded.
3. **Outer step**: search the whole envelope at the new design; add every point that violates a
   requirement by more than the tolerance; repeat until the search finds none or
   ``max_iterations`` searches are spent.
4. **Confirmation**: fly the design over the envelope in closed loop (``middeck verify``). A
   requirement that only the closed loop sees (hold error, leaving the box, peak speed) that
   fails adds its point with its screened margins tightened by ``tighten`` (and the tightening
   grows each time it fails again); the loop returns to 2.

Convergence: the search finds no violation beyond ``tolerance`` (relative, on every normalised
slack) and the objective moved by less than ``tolerance`` relative between the last two
iterations, or the iteration cap is reached (the result says which).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .evaluate import Evaluator, Judged, Point
from .spec import DesignSpec

MAX_COMBOS = 64
"""Discrete combinations enumerated exactly; beyond, differential evolution searches them."""

EPS = 1e-9
"""The slack the inner problem asks of every constraint, so that the optimiser's last digits
leave the design on the feasible side (a margin of exactly 1 passes; 1 - 1e-12 does not)."""


@dataclass
class Solution:
    """The inner problem's answer on a set of points."""

    x: np.ndarray
    combo: tuple
    judged: Judged
    tried: list = field(default_factory=list)  # every Judged design of this solve


def _starts(spec: DesignSpec, previous: np.ndarray | None) -> list[np.ndarray]:
    cont = spec.continuous
    if not cont:
        return [np.zeros(0)]
    lo = np.array([v.low for v in cont])
    hi = np.array([v.high for v in cont])
    present = np.array(
        [
            min(max(float(v.present() if v.present() is not None else lo[i]), lo[i]), hi[i])
            for i, v in enumerate(cont)
        ]  # fmt: skip
    )
    out = [present, 0.5 * (lo + hi), hi.copy(), lo.copy()]
    if previous is not None:
        out.insert(0, np.clip(previous, lo, hi))
    return out


def _solve_continuous(ev: Evaluator, combo, points, previous) -> tuple:
    """(best feasible Judged or None, least-violating Judged, None, every Judged)."""
    from scipy.optimize import minimize

    spec = ev.spec
    cont = spec.continuous
    tried: list[Judged] = []
    if not cont:
        j = ev.judge(np.zeros(0), combo, points)
        tried.append(j)
        return (j if j.feasible else None), j, np.zeros(0), tried
    bounds = [(v.low, v.high) for v in cont]
    span = np.array([max(h - lo, 1e-300) for lo, h in bounds])
    lo = np.array([b[0] for b in bounds])
    ref = None

    def unit(u):  # the optimiser works on [0, 1] per variable
        return lo + np.clip(u, 0.0, 1.0) * span

    cache: dict = {}

    def judged(u) -> Judged:
        k = tuple(np.round(u, 13))
        if k not in cache:
            cache[k] = ev.judge(unit(u), combo, points)
            tried.append(cache[k])
        return cache[k]

    best = None
    least = None
    for x0 in _starts(spec, previous):
        j0 = judged((x0 - lo) / span)
        if ref is None:
            ref = max(abs(j0.objective), 1e-300) if math.isfinite(j0.objective) else 1.0
        res = minimize(
            lambda u, ref=ref: judged(u).objective / ref,
            (x0 - lo) / span,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * len(cont),
            constraints=[{"type": "ineq", "fun": lambda u: judged(u).slacks - EPS}],
            options={"maxiter": 200, "ftol": 1e-12},
        )
        for j in (judged(res.x), j0):
            if j.feasible and (best is None or j.objective < best.objective):
                best = j
            if least is None or j.worst > least.worst:
                least = j
    return best, least, None, tried


def solve(ev: Evaluator, points: list[Point], previous=None) -> Solution:
    """The inner problem on ``points``: the cheapest feasible design, else the least violating."""
    spec = ev.spec
    combos = spec.combos()
    tried: list[Judged] = []
    best: tuple | None = None
    least: tuple | None = None
    if len(combos) <= MAX_COMBOS:
        for combo in combos:
            f, lv, _, t = _solve_continuous(ev, combo, points, previous)
            tried.extend(t)
            if f is not None and (best is None or f.objective < best[1].objective):
                best = (combo, f)
            if least is None or lv.worst > least[1].worst:
                least = (combo, lv)
    else:
        best, least = _evolve(ev, points, tried)
    combo, j = best if best is not None else least
    x = np.array([j.design[v.name] for v in spec.continuous], dtype=float)
    return Solution(x, combo, j, tried)


def _evolve(ev: Evaluator, points, tried):
    """Differential evolution over every variable (discrete ones as integer option indices)."""
    from scipy.optimize import differential_evolution

    spec = ev.spec
    cont, disc = spec.continuous, spec.discrete
    bounds = [(v.low, v.high) for v in cont] + [(0, len(v.values) - 1) for v in disc]
    integrality = [False] * len(cont) + [True] * len(disc)

    def penalised(z):
        j = ev.judge(z[: len(cont)], tuple(int(round(k)) for k in z[len(cont) :]), points)
        tried.append(j)
        if not math.isfinite(j.objective):
            return 1e30
        return j.objective * (1.0 + 1e3 * max(0.0, -j.worst)) + 1e3 * max(0.0, -j.worst)

    res = differential_evolution(
        penalised, bounds, integrality=integrality, seed=spec.seed, maxiter=60, popsize=10,
        tol=1e-8, polish=False,
    )  # fmt: skip
    del res  # the penalised optimum; the answer is the cheapest feasible design it tried
    feasible = [j for j in tried if j.feasible]
    best = min(feasible, key=lambda j: j.objective) if feasible else None
    least = max(tried, key=lambda j: j.worst)

    def combo_of(j):
        return tuple(list(v.values).index(j.design[v.name]) for v in disc)

    return (
        (combo_of(best), best) if best is not None else None,
        (combo_of(least), least),
    )
