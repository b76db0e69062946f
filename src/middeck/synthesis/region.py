"""The operating region of hardware that cannot change: where over the envelope it passes.

Over two envelope dimensions (altitude against cabin pressure by default), one map per option of
the attitude dimension, the worst normalised slack of the screened requirements (each axis's
authority margin and the margin along the worst disturbance against ``min_margin``, the runaway
energy against its limit) over every other dimension: continuous ones on
:data:`OTHER_SAMPLES` points each, discrete ones enumerated, the fans' subset exact (every
combination up to :data:`MAX_COMBINATIONS`, beyond that the worst of a seeded sample, said
so). The grid is refined at the boundary: along the first dimension, each pair of neighbouring
cells of which one passes and one fails is bisected :data:`REFINE` times. The margin along the
worst disturbance is taken at each cell's worst combination of the other dimensions (a linear
programme per axis).

The statement names, per attitude, where the design passes: everywhere, nowhere, or above (or
below) a boundary value of the first dimension at each value of the second.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..scenario.schema import Scenario
from ..verification import envelope as ev_mod
from ..verification.envelope import Envelope, EnvelopeError
from ..verification.explain import SURFACE_WORDS, attitude_words  # noqa: F401 (re-exported)
from ..verification.screen import AXIS_KEYS, Screen, directional_margin, wrench_at

GRID = (9, 5)
"""Cells along the first and the second dimension."""
OTHER_SAMPLES = 7
"""Samples of each other continuous dimension (both ends included)."""
REFINE = 5
"""Bisections of each boundary interval along the first dimension."""
MAX_COMBINATIONS = 64
"""Combinations of the other dimensions taken exhaustively; beyond, a sample (:data:`SAMPLES`)."""
SAMPLES = 96
"""Combinations of the other dimensions sampled beyond :data:`MAX_COMBINATIONS`."""
KEEP = 8
"""Sampled combinations kept for every cell: the worst at the maps' corners and centres."""


@dataclass
class Map:
    """The worst slack over one attitude: ``slack[i, j]`` at ``a[i]``, ``b[j]`` (>= 0 passes)."""

    attitude: object
    a: np.ndarray
    b: np.ndarray
    slack: np.ndarray
    boundary: list = field(default_factory=list)  # (b value, a boundary value, "above"/"below")

    @property
    def words(self) -> str:
        return attitude_words(self.attitude)


@dataclass
class Others:
    """How the dimensions not mapped were taken at each cell."""

    keys: list[str]
    combinations: int  # on their lattice (OTHER_SAMPLES per continuous component)
    sampled: int  # judged (all of them when exhaustive)
    used: int  # at every cell
    exhaustive: bool

    def words(self) -> str:
        if not self.keys:
            return "no other dimensions"
        if self.exhaustive:
            return f"the other dimensions at their worst of all {self.combinations} combinations"
        return (
            f"the other dimensions at their worst of {self.used} combinations: the worst of "
            f"{self.sampled} sampled from {self.combinations:,} (a sample may miss a worse one, "
            "so this map can be optimistic; verify searches the whole envelope)"
        )


@dataclass
class Region:
    scenario: str
    dims: tuple[str, str]
    maps: list[Map]
    evaluations: int = 0
    others: Others | None = None

    @property
    def everywhere(self) -> bool:
        return all(np.all(m.slack >= 0) for m in self.maps)

    @property
    def exit_code(self) -> int:
        return 0 if self.everywhere else 1

    def statement(self, m: Map) -> str:
        a, b = self.dims
        where = "" if m.attitude is None else f" in {m.words} attitude"
        if np.all(m.slack >= 0):
            return f"passes{where} over the whole {a} x {b} range"
        if np.all(m.slack < 0):
            return f"fails{where} everywhere in {a} x {b}"
        parts = []
        for bv, av, side in m.boundary:
            if side == "none":
                parts.append(f"nowhere at {b} = {bv:g}")
            elif side == "all":
                parts.append(f"at any {a} at {b} = {bv:g}")
            else:
                parts.append(f"only {side} {a} = {av:.4g} at {b} = {bv:g}")
        return f"passes{where} " + "; ".join(parts)

    def text(self) -> list[str]:
        out = [f"operating region of {self.scenario} over {self.dims[0]} x {self.dims[1]}"]
        for m in self.maps:
            out.append("  " + self.statement(m))
        if self.others is not None:
            out.append("  (" + self.others.words() + ")")
        if self.everywhere:
            out.append("PASS: the design passes the whole envelope (screened)")
        elif all(np.all(m.slack < 0) for m in self.maps):
            out.append("FAIL: the design passes nowhere in the mapped range (screened)")
        else:
            out.append("FAIL: the design passes only in the region above (screened)")
        return out

    def to_dict(self) -> dict:
        return {
            "kind": "region",
            "scenario": self.scenario,
            "dims": list(self.dims),
            "everywhere": self.everywhere,
            "maps": [
                {
                    "attitude": m.attitude,
                    "attitude_words": m.words,
                    "a": m.a.tolist(),
                    "b": m.b.tolist(),
                    "slack": [
                        [None if not math.isfinite(v) else float(v) for v in row] for row in m.slack
                    ],  # fmt: skip
                    "boundary": [list(x) for x in m.boundary],
                    "statement": self.statement(m),
                }
                for m in self.maps
            ],
            "evaluations": self.evaluations,
            "others": None
            if self.others is None
            else {**vars(self.others), "words": self.others.words()},
        }


def _dims(env: Envelope, dims) -> tuple:
    cont = {d.key: d for d in env.continuous if d.kind == "range"}
    if dims is None:
        if "orbit.altitude_km" in cont and "cabin.pressure_psi" in cont:
            dims = ("orbit.altitude_km", "cabin.pressure_psi")
        else:
            dims = tuple(list(cont)[:2])
    if len(dims) != 2 or any(d not in cont for d in dims):
        raise EnvelopeError(
            "--region",
            f"needs two range dimensions of the envelope (have {sorted(cont) or 'none'})",
        )
    return cont[dims[0]], cont[dims[1]]


def operating_region(
    scenario: Scenario,
    envelope: Envelope | dict | None = None,
    dims: tuple[str, str] | None = None,
    grid: tuple[int, int] = GRID,
    progress=None,
    max_combinations: int = MAX_COMBINATIONS,
    samples: int = SAMPLES,
    keep: int = KEEP,
    seed: int = 0,
) -> Region:
    """Map where ``scenario`` passes its screened requirements over ``envelope`` (module notes).

    Parameters
    ----------
    max_combinations : the other dimensions are taken exhaustively (every combination of their
        lattice) up to this many combinations; beyond, ``samples`` of them are drawn (seeded by
        ``seed``, both ends of every dimension included), judged at the corners and the centre of
        each map, and the ``keep`` worst used at every cell. A sample is a subset of the lattice,
        so a sampled map is never more pessimistic than the exhaustive one and may be more
        optimistic; :attr:`Region.others` says which was done.
    """
    if envelope is None:
        env = ev_mod.of_scenario(scenario)
        if env is None:
            raise EnvelopeError("envelope", "the scenario has no [envelope]; give one")
    elif isinstance(envelope, dict):
        env = ev_mod.parse(envelope, scenario)
    else:
        env = envelope
    base = scenario.model_copy(update={"envelope": None, "design": None})
    da, db = _dims(env, dims)
    attitude = next((d for d in env.dimensions if d.key == "host.attitude"), None)
    others_c = [d for d in env.continuous if d not in (da, db)]
    others_d = [d for d in env.dimensions if d.kind == "choice" and d is not attitude]
    screen = Screen(base, env.screen_dt_s, env.subset.options if env.subset else ())
    req = base.requirements
    choices = []  # per other dimension, the values it takes (as overrides)
    for d in others_c:
        axes = [np.linspace(lo, hi, OTHER_SAMPLES) for lo, hi in zip(d.low, d.high, strict=True)]
        choices.append([d.overrides(list(v)) for v in itertools.product(*axes)])
    for d in others_d:
        choices.append([d.overrides(k) for k in range(len(d.options))])
    total = math.prod(len(c) for c in choices)
    exhaustive = total <= max_combinations
    if exhaustive:
        combos = [_merge(c) for c in itertools.product(*choices)]
    else:  # a seeded sample of the same lattice of combinations, narrowed below
        rng = np.random.default_rng(seed)
        picks = {tuple(0 for _ in choices), tuple(len(c) - 1 for c in choices)}
        while len(picks) < min(samples, total):
            picks.add(tuple(int(rng.integers(len(c))) for c in choices))
        combos = [_merge(c[i] for c, i in zip(choices, p, strict=True)) for p in sorted(picks)]
    sampled = len(combos)

    def slack(ov: dict) -> float:
        """The worst normalised slack at a point over the other dimensions."""
        worst, worst_case = math.inf, None
        for extra in combos:
            point = {**ov, **extra}  # the fans' subset is exact per axis in the screen
            s, peaks, case = screened_slack(point)
            if s < worst:
                worst, worst_case = s, (point, peaks, case)
        point, peaks, case = worst_case
        _, _, (b, lo, hi) = screen.authority(point, screen.scenario(point))
        direction = min(
            (directional_margin(b, lo, hi, wrench_at(case, ax)) for ax in peaks if ax.peak > 0),
            default=math.inf,
        )
        return min(worst, direction / req.min_margin - 1.0)

    def screened_slack(point: dict):
        vals, peaks, case = screen.values(point)
        s = min(vals[k] / req.min_margin for k in AXIS_KEYS) - 1.0
        return min(s, 1.0 - vals["runaway_energy"] / req.impact_energy_limit_J), peaks, case

    options = attitude.options if attitude is not None else [None]
    a_vals = np.linspace(da.low[0], da.high[0], grid[0])
    b_vals = np.linspace(db.low[0], db.high[0], grid[1])
    if not exhaustive:
        # Keep the combinations that are worst somewhere on the map: each sampled one judged at
        # the corners and the centre of every attitude's map, the `keep` worst by their least
        # slack there (each anchor's own worst always kept).
        anchors = [
            {**(attitude.overrides(n) if attitude is not None else {}), da.key: float(av),
             db.key: float(bv)}
            for n in range(len(options))
            for av, bv in itertools.chain(
                itertools.product((a_vals[0], a_vals[-1]), (b_vals[0], b_vals[-1])),
                [(a_vals[len(a_vals) // 2], b_vals[len(b_vals) // 2])],
            )
        ]  # fmt: skip
        if progress:
            progress(f"judging {sampled} sampled combinations of the other dimensions")
        table = np.array([[screened_slack({**a, **c})[0] for c in combos] for a in anchors])
        own = {int(i) for i in table.argmin(axis=1)}
        ranked = [int(i) for i in np.argsort(table.min(axis=0), kind="stable")]
        chosen = sorted(own | set(ranked[: max(keep - len(own), 0)]))
        combos = [combos[i] for i in chosen]
    maps = []
    for n, opt in enumerate(options):
        att = attitude.overrides(n) if attitude is not None else {}
        if progress:
            progress(f"mapping {attitude_words(opt) if opt is not None else 'the envelope'}")
        table = np.empty((grid[0], grid[1]))
        for i, av in enumerate(a_vals):
            for j, bv in enumerate(b_vals):
                table[i, j] = slack({**att, da.key: float(av), db.key: float(bv)})
        m = Map(opt, a_vals, b_vals, table)
        for j, bv in enumerate(b_vals):

            def at(av, bv=bv, att=att):
                return slack({**att, da.key: float(av), db.key: float(bv)})

            edge, side = _boundary(a_vals, table[:, j], at)
            m.boundary.append((float(bv), edge, side))
        maps.append(m)
    others = Others([d.key for d in others_c + others_d], total, sampled, len(combos), exhaustive)
    return Region(scenario.name, (da.key, db.key), maps, screen.evaluations, others)


def _merge(parts) -> dict:
    return {k: v for part in parts for k, v in part.items()}


def _boundary(a_vals, column, slack_at) -> tuple[float, str]:
    """(the boundary value of the first dimension, which side passes) along one column,
    refined by bisection; ``("all")`` or ``("none")`` when the column does not change."""
    ok = column >= 0
    if ok.all():
        return (math.nan, "all")
    if not ok.any():
        return (math.nan, "none")
    # the first change from failing to passing (or back), refined
    for i in range(len(a_vals) - 1):
        if ok[i] != ok[i + 1]:
            lo, hi = a_vals[i], a_vals[i + 1]
            ok_lo = ok[i]
            for _ in range(REFINE):
                mid = 0.5 * (lo + hi)
                if (slack_at(mid) >= 0) == ok_lo:
                    lo = mid
                else:
                    hi = mid
            edge = hi if not ok_lo else lo
            return (float(edge), "above" if not ok_lo else "below")
    return (math.nan, "none")
