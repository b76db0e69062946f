"""The thrust window the envelope sets, per axis (thesis section 4.1, computed).

For each force axis and sign and each torque axis (both ways):

* **the least authority** that passes every envelope point with ``min_margin``: the largest,
  over the envelope's evaluated points, of the disturbance along that way divided by the
  point's density ratio (the authority scales with the cabin density), times ``min_margin``;
  on a torque axis with reaction wheels, plus ``min_dumping_margin`` times the dumping need and
  the torque the valves' dead band may withhold;
* **the most that runaway safety allows**: every thruster stuck in the worst combination must
  give at most ``impact_energy_limit_J`` over ``runaway_distance_m``. Scaling every thruster by
  k scales the runaway force and every authority by k, so the design's authority times
  ``E_limit / E_runaway`` at the envelope's densest point is the most along each axis.

Both are stated at the reference cabin density, with the envelope point that sets each. A window
whose least exceeds its most cannot be met by any thrust scale; the dimension whose range closes
it is the one whose worst end, left out, opens the window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import params
from ..scenario.schema import Scenario
from ..verification.envelope import Envelope

ROWS = (
    ("force", "x", "+"),
    ("force", "x", "-"),
    ("force", "y", "+"),
    ("force", "y", "-"),
    ("force", "z", "+"),
    ("force", "z", "-"),
    ("torque", "x", "+-"),
    ("torque", "y", "+-"),
    ("torque", "z", "+-"),
)
"""The window's rows: a force axis and sign, or a torque axis (both ways)."""


@dataclass
class Row:
    """One axis (and sign) of the thrust window, at the reference cabin density."""

    kind: str  # "force" or "torque"
    axis: str
    sign: str
    least: float  # [N or N m] the least authority that passes the envelope
    most: float  # [N or N m] the most runaway safety allows
    present: float  # [N or N m] the design's authority that way
    least_point: dict = field(default_factory=dict)
    most_point: dict = field(default_factory=dict)
    closed_by: str = ""  # when empty: the dimension whose range closes it, in words

    @property
    def unit(self) -> str:
        return "N" if self.kind == "force" else "N m"

    @property
    def empty(self) -> bool:
        return self.least > self.most

    @property
    def label(self) -> str:
        return f"{self.kind} {'along' if self.kind == 'force' else 'about'} {self.sign}{self.axis}"

    def to_dict(self) -> dict:
        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        return {
            "kind": self.kind,
            "axis": self.axis,
            "sign": self.sign,
            "least": num(self.least),
            "most": num(self.most),
            "present": num(self.present),
            "unit": self.unit,
            "empty": self.empty,
            "least_point": self.least_point,
            "most_point": self.most_point,
            "closed_by": self.closed_by,
        }


def _need_row(loads: np.ndarray) -> np.ndarray:
    """(9,) the disturbance of each window row from a (6, 2) loads array."""
    out = np.empty(9)
    out[:6] = loads[:3].reshape(-1)  # force x+, x-, y+, y-, z+, z-
    out[6:] = loads[3:].max(axis=1)  # torque axes, the larger way
    return out


def present_authority(s: Scenario) -> np.ndarray:
    """(9,) the design's authority of each row at the reference density: pure force along
    +-x, +-y, +-z and pure torque about x, y, z (both ways)."""
    ref = s.with_overrides({"cabin.pressure_psi": s.cabin.reference_pressure_psi})
    d = np.zeros((9, 6))
    for i, (kind, axis, sign) in enumerate(ROWS):
        j = "xyz".index(axis) + (0 if kind == "force" else 3)
        d[i, j] = -1.0 if sign == "-" else 1.0
    along = params.authority_along(ref, d)
    both = params.axis_authority(ref)[3:]
    along[6:] = both  # a torque axis both ways: the smaller of + and -
    return along


def thrust_window(scenario: Scenario, env: Envelope, result, min_margin=None) -> list[Row]:
    """The thrust window of ``scenario`` over the envelope its search ``result`` covered.

    result : a :class:`~middeck.verification.search.SearchResult` (its ``loads``).
    min_margin : the authority margin to hold (default ``requirements.min_margin``).
    """
    req = scenario.requirements
    margin = req.min_margin if min_margin is None else float(min_margin)
    need = np.array([_need_row(ld) for *_, ld in result.loads]) * margin  # (P, 9)
    points = [env.point_overrides(x, o, i) for x, o, i, _ in result.loads]
    extra = np.zeros(9)
    if scenario.wheels.enabled and scenario.thrusters.enabled:
        budget = params.wheel_budget(scenario)
        extra[6:] = (
            scenario.wheels.requirements.min_dumping_margin * budget["need_D"]
            + budget["deadband_D"][3:]
        )
    need = need + extra
    present = present_authority(scenario)
    # the runaway: its energy scales with the authority; the densest point sets it
    runaway = [r for r in result.records if r[0] == "runaway_energy"]
    worst = max(runaway, key=lambda r: r[1]) if runaway else None
    e_limit = req.impact_energy_limit_J
    scale = e_limit / worst[1] if worst is not None and worst[1] > 0 else math.inf
    most_point = env.point_overrides(worst[2], worst[3], worst[4]) if worst is not None else {}
    rows = []
    for i, (kind, axis, sign) in enumerate(ROWS):
        k = int(np.argmax(need[:, i])) if len(need) else 0
        least = float(need[k, i]) if len(need) else 0.0
        # the most, at the reference density: the present authority times E_limit / E at the
        # densest point (the runaway and every authority scale alike with the thrust)
        most = float(present[i] * scale) if math.isfinite(scale) else math.inf
        row = Row(kind, axis, sign, least, most, float(present[i]), points[k] if points else {},
                  most_point)  # fmt: skip
        rows.append(row)
    for i, row in enumerate(rows):
        if row.empty:
            row.closed_by = _closing(env, result, need[:, i], row, scale, present[i])
    return rows


def _closing(env: Envelope, result, need: np.ndarray, row: Row, scale: float, present) -> str:
    """In words: the envelope dimension whose worst end, left out, opens an empty window."""
    xs = np.array([x for x, *_ in result.loads]) if result.loads else np.zeros((0, 0))
    outer = [o for _, o, _, _ in result.loads]
    inner = [i for _, _, i, _ in result.loads]
    most = present * scale
    col = 0
    best = None
    for d in env.continuous:
        for j in range(d.width):
            lo, hi = d.low[j], d.high[j]
            v = xs[:, col + j] if xs.size else np.zeros(0)
            span = hi - lo
            k = int(np.argmax(need))
            at_low = abs(v[k] - lo) <= abs(v[k] - hi) if v.size else True
            keep = (v > lo + 0.25 * span) if at_low else (v < hi - 0.25 * span)
            if keep.any() and need[keep].max() <= most:
                name = d.key + (f"[{j}]" if d.width > 1 else "")
                end = lo if at_low else hi
                best = best or (
                    f"at {name} = {end:g} the least authority exceeds the runaway ceiling"
                )
        col += d.width
    if best:
        return best
    for side, combos in ((True, outer), (False, inner)):
        for n, d in enumerate(env.discrete(side)):
            k = int(np.argmax(need))
            worst_opt = combos[k][n] if combos else 0
            keep = np.array([c[n] != worst_opt for c in combos], dtype=bool)
            if keep.any() and need[keep].max() <= most:
                val = d.options[worst_opt]
                return f"at {d.key} = {val!r} the least authority exceeds the runaway ceiling"
    return "no single dimension closes it: no thrust scale passes the whole envelope"


def window_text(rows: list[Row]) -> list[str]:
    """A few lines: each row's least, its present authority and its most."""
    out = ["thrust window (at the reference cabin density)"]
    for r in rows:
        scale = 1e3
        u = "mN" if r.kind == "force" else "mN m"
        state = "EMPTY" if r.empty else ("ok" if r.least <= r.present <= r.most else "outside")
        out.append(
            f"  {r.label:<18} least {r.least * scale:8.3f}  present {r.present * scale:8.3f}  "
            f"most {r.most * scale:8.3f} {u}  {state}"
        )
        if r.empty:
            out.append(f"      {r.closed_by}")
    return out
