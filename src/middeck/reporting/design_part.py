"""The report's "What would make it pass": the thrust window, a sizing chart, the region.

Shown whenever the verdict fails or the scenario has a ``[design]``. The thrust window comes from
the verdict's own envelope search (no second search); the sizing chart judges a grid of designs
of the two variables that move the objective most (the scenario's ``[design]``, or the scales of
the thrusters that push within the x-y plane and of those along z) on the verdict's worst points,
each requirement's boundary drawn, the feasible region shaded, the present design and the
cheapest one on those points marked (screened: ``middeck design`` searches and confirms); the
operating region maps where the present design passes.
"""

from __future__ import annotations

import math

import numpy as np

from ..plots.style import plt
from ..synthesis import spec as spec_mod
from ..synthesis.evaluate import Evaluator, Point
from ..synthesis.optimise import solve
from ..synthesis.region import operating_region
from ..synthesis.window import thrust_window
from ..verification.envelope import EnvelopeError

GRID = 9
"""Designs per variable of the sizing chart."""

LABELS = {
    "margin_force_x": "force x",
    "margin_force_y": "force y",
    "margin_force_z": "force z",
    "margin_torque_x": "torque x",
    "margin_torque_y": "torque y",
    "margin_torque_z": "torque z",
    "margin_direction": "worst direction",
    "runaway_energy": "runaway energy",
    "cooling_flow": "cooling flow",
}


def default_spec(scenario) -> dict:
    """Two thrust scales: the thrusters that push within the x-y plane, and those along z."""
    units = scenario.thrusters.units
    z = [i for i, u in enumerate(units) if abs(u.direction_D[2]) > 0.5]
    xy = [i for i in range(len(units)) if i not in z]
    groups = [("in-plane thrusters", xy), ("z thrusters", z)] if z and xy else [
        ("first half", list(range(len(units) // 2))),
        ("second half", list(range(len(units) // 2, len(units)))),
    ]  # fmt: skip
    variables = {}
    for n, (_label, idx) in enumerate(groups):
        name = ("plane", "vertical")[n] if z and xy else ("a", "b")[n]
        variables[name] = {
            "keys": [f"thrusters.units[{i}].force_scale" for i in idx],
            "low": 0.5,
            "high": 4.0,
            "scale": True,
        }
    return {"objective": "thrust", "variables": variables}, [g[0] for g in groups]


def _two(spec, ev, points):
    """The two continuous variables that move the objective most (finite differences)."""
    cont = spec.continuous
    if len(cont) <= 2:
        return list(range(len(cont)))
    x0 = np.array([v.present() if isinstance(v.present(), float) else v.low for v in cont])
    base = ev.judge(x0, (0,) * len(spec.discrete), points).objective
    moves = []
    for i, v in enumerate(cont):
        x = x0.copy()
        x[i] = min(v.high, x0[i] + 0.05 * (v.high - v.low))
        moves.append(abs(ev.judge(x, (0,) * len(spec.discrete), points).objective - base))
    return list(np.argsort(moves)[::-1][:2])


def window_figure(rows):
    fig, ax = plt.subplots(figsize=(8.5, 4.2), constrained_layout=True)
    y = np.arange(len(rows))[::-1]
    scale = 1e3
    for yi, r in zip(y, rows, strict=True):
        ax.barh(yi, r.present * scale, color="#9ecae1", height=0.6,
                label="present" if yi == y[0] else None)  # fmt: skip
        ax.plot([r.least * scale], [yi], "v", color="#d62728", ms=9,
                label="least that passes" if yi == y[0] else None)  # fmt: skip
        if math.isfinite(r.most):
            ax.plot([r.most * scale], [yi], "^", color="#2ca02c", ms=9,
                    label="most runaway allows" if yi == y[0] else None)  # fmt: skip
    ax.set_yticks(y, [f"{r.label} [{'mN' if r.kind == 'force' else 'mN m'}]" for r in rows])
    ax.set_xscale("symlog", linthresh=0.1)
    top = max([r.present for r in rows] + [r.least for r in rows]
              + [r.most for r in rows if math.isfinite(r.most)])  # fmt: skip
    ax.set_xlim(0.0, 1.6 * top * scale)
    ax.set_xlabel("authority at the reference cabin density")
    ax.legend(fontsize=9, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, frameon=False)
    ax.set_title("Thrust window over the envelope", fontsize=11)
    return fig


def sizing_chart(spec, ev, points, names, present, optimum):
    """The two variables' plane: each requirement's boundary, the feasible region, the designs."""
    (i, j) = names
    cont = spec.continuous
    vi, vj = cont[i], cont[j]
    a = np.linspace(vi.low, vi.high, GRID)
    b = np.linspace(vj.low, vj.high, GRID)
    combo = (0,) * len(spec.discrete)
    x_fixed = np.array([v.present() if isinstance(v.present(), float) else v.low for v in cont])
    slack: dict = {}
    obj = np.full((GRID, GRID), np.nan)
    for n, av in enumerate(a):
        for m, bv in enumerate(b):
            x = x_fixed.copy()
            x[i], x[j] = av, bv
            jd = ev.judge(x, combo, points)
            obj[m, n] = jd.objective
            for (key, _), s in zip(jd.labels, jd.slacks, strict=True):
                slack.setdefault(key, np.full((GRID, GRID), np.inf))
                slack[key][m, n] = min(slack[key][m, n], s)
    fig, ax = plt.subplots(figsize=(7.5, 5.6), constrained_layout=True)
    feasible = np.all([s >= 0 for s in slack.values()], axis=0)
    ax.contourf(a, b, feasible.astype(float), levels=[0.5, 1.5], colors=["#c7e9c0"])
    cs = ax.contour(a, b, obj, levels=8, colors="0.6", linewidths=0.6)
    ax.clabel(cs, fontsize=7, fmt="%.3g")
    colors = plt.cm.tab10.colors
    for n, (key, s) in enumerate(sorted(slack.items())):
        if not np.all(np.isfinite(s)) or s.min() >= 0 or s.max() < 0:
            continue
        c = ax.contour(a, b, s, levels=[0.0], colors=[colors[n % 10]], linewidths=1.8)
        ax.clabel(c, fmt={0.0: LABELS.get(key, key)}, fontsize=8)
    ax.plot([present[i]], [present[j]], "ko", ms=8, label="present")
    if optimum is not None:
        ax.plot([optimum[i]], [optimum[j]], "*", color="#d62728", ms=14,
                label="cheapest on the verdict's points")  # fmt: skip
    ax.set_xlabel(f"{vi.name}")
    ax.set_ylabel(f"{vj.name}")
    ax.set_title("Sizing chart: each requirement's boundary; feasible region shaded", fontsize=10)
    ax.legend(fontsize=9, loc="upper right")
    return fig


def region_figure(region):
    n = len(region.maps)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 3.8), constrained_layout=True, squeeze=False)
    for ax, m in zip(axes[0], region.maps, strict=True):
        mesh = ax.pcolormesh(m.b, m.a, m.slack, cmap="RdYlGn", vmin=-1, vmax=1, shading="auto")
        if m.slack.min() < 0 < m.slack.max():
            ax.contour(m.b, m.a, m.slack, levels=[0.0], colors="k", linewidths=1.5)
        for bv, edge, side in m.boundary:
            if side in ("above", "below"):
                ax.plot([bv], [edge], "k.", ms=6)
        ax.set_xlabel(region.dims[1])
        ax.set_ylabel(region.dims[0])
        ax.set_title(m.words, fontsize=9)
    fig.colorbar(mesh, ax=axes[0].tolist(), label="worst slack (>= 0 passes)", shrink=0.9)
    return fig


def design_part(scenario, verify_result, png) -> dict | None:
    """The section's data and figures (None when the verdict passes and there is no design)."""
    if verify_result is None or verify_result.search is None:
        return None
    if verify_result.ok and scenario.design is None:
        return None
    env = verify_result.envelope_spec
    base = scenario.model_copy(update={"envelope": None, "design": None})
    window = thrust_window(base, env, verify_result.search)
    out = {"window": [r.to_dict() | {"label": r.label} for r in window]}
    out["figure_window"] = png(window_figure(window))
    # the sizing chart
    if scenario.design is not None:
        spec = spec_mod.of_scenario(scenario)
        labels = None
    else:
        table, labels = default_spec(base)
        spec = spec_mod.parse(table, base)
    ev = Evaluator(base, spec, env.screen_dt_s, env.subset.options if env.subset else ())
    points = []
    seen = set()
    for cands in verify_result.search.candidates.values():
        for c in cands:
            p = Point(dict(c.overrides))
            if p.ident not in seen:
                seen.add(p.ident)
                points.append(p)
    if len(spec.continuous) >= 2:
        pair = _two(spec, ev, points)
        present = np.array([v.present() if isinstance(v.present(), float) else v.low
                            for v in spec.continuous])  # fmt: skip
        sol = solve(ev, points)
        optimum = sol.x if sol.judged.feasible else None
        out["figure_sizing"] = png(sizing_chart(spec, ev, points, pair, present, optimum))
        out["sizing"] = {
            "variables": [spec.continuous[k].name for k in pair],
            "labels": labels,
            "optimum": None if optimum is None else sol.judged.design,
            "optimum_objective": sol.judged.objective if optimum is not None else None,
            "present_objective": ev.judge(present, (0,) * len(spec.discrete), points).objective,
            "objective": ", ".join(spec.objective),
            "points": len(points),
        }
    # the operating region
    try:
        region = operating_region(base, env)
    except EnvelopeError:  # an envelope without two range dimensions: no map
        region = None
    if region is not None:
        out["region"] = [region.statement(m) for m in region.maps]
        if region.others is not None:
            out["region"].append("(" + region.others.words() + ")")
        out["figure_region"] = png(region_figure(region))
    return out
