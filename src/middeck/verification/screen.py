"""The screening model: the disturbance at home, source by source, and what it does to margins.

With the free-flyer held at home, at rest and aligned with the cabin, its disturbance is a sum
over sources (MODEL.md section 10; :mod:`middeck.core.sources`):

* the host's part: every source but the jets and the ventilation's drag (the apparent forces
  and torques, the orbital offset, the free-flyer's own gravity gradient, and an air field's drag
  at home, which follows the field in time), a time series from one host propagation;
* the ventilation's drag, a constant;
* the jets' part, a constant per fan (the jets do not depend on the host), proportional to the
  cabin air density, as the thrusters' authority is.

Each part is cached by what it reads: the tables and declared reads of its sources
(:attr:`middeck.core.sources.Source.reads`), matched against a point's overrides by
:func:`middeck.scenario.keys.touching`. An air field reads the cabin (its drag scales with the
density and, combined with the ventilation, uses it), so the host's part is recomputed for each
cabin pressure when a field is on.

So for an axis e and a sign, the peak over time of the total along e is the host's peak plus the
fixed fans' sum plus, over the optional fans (the envelope's ``subset_of``), exactly the positive
projections: the worst subset is found from the signs, not by trying 2^F subsets
(:func:`worst_peaks`; ``tests/test_verify.py`` checks it against brute force).

Assumptions and limitations
---------------------------
* The free-flyer sits at home, at rest and aligned with C. In the closed loop it moves by
  millimetres and turns by milliradians, so the closed-loop peak (which ``verify`` confirms)
  differs from the screened one by the change of the jets over that motion.
* The screened peak uses the host series at ``screen_dt_s`` (1 s by default); the closed-loop
  hold samples every step.
* An air field is screened at home, at rest: its drag over the shell at the home point, in
  time. The closed loop samples it along the free-flyer's path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import params
from ..core import sources as src
from ..core.cabin_drag import cabin_drag_kernel
from ..engine.flyer import (
    FAULT_NONE,
    allocate_records,
    drift_kernel,
    initial_flyer_state,
    jets_at,
)
from ..engine.host import propagate_host
from ..params import memo
from ..params.memo import section_key
from ..scenario.errors import split_path
from ..scenario.keys import touching
from ..scenario.schema import Scenario
from ..sim import requirements as rq

AXIS_KEYS = tuple(f"margin_{k}_{a}" for k in ("force", "torque") for a in "xyz")
"""The screened per-axis margins, in wrench order (force x, y, z in C, torque x, y, z in D)."""


def fast_apply(scenario: Scenario, overrides: dict) -> Scenario:
    """The scenario with dotted overrides set by nested copies, without re-validation.

    For the search's inner loop only: every dimension was validated at its corners when the
    envelope was parsed, and the candidates are validated again before the closed loop runs.
    """
    for key, value in overrides.items():
        scenario = _set(scenario, split_path(key), value)
    return scenario


def _set(node, parts, value):
    """``node`` (a model or a sequence of models) with ``parts`` (names and list indices) set."""
    head, rest = parts[0], parts[1:]
    if isinstance(head, int):
        items = list(node)
        items[head] = _set(items[head], rest, value) if rest else value
        return type(node)(items)
    if not rest:
        old = getattr(node, head)
        if isinstance(old, tuple | list) and isinstance(value, tuple | list):
            value = type(old)(value)  # the schema's own sequence type (tuple or list)
        return node.model_copy(update={head: value})
    return node.model_copy(update={head: _set(getattr(node, head), rest, value)})


@dataclass(frozen=True)
class Case:
    """The screened disturbance of one fully specified case (all but the optional fans).

    host : (T, 6) the host's part (force in C, torque in D) over time [N, N m].
    fixed : (6,) the jets that are on whatever the subset (and the extra jets).
    optional : (F, 6) each optional fan's wrench.
    optional_names : their names.
    authority : (6,) pure force and torque authority per axis, both ways [N, N m].
    runaway : the runaway dict of :func:`middeck.sim.requirements.runaway`.
    t : (T,) [s] the host series' times.
    """

    host: np.ndarray
    fixed: np.ndarray
    optional: np.ndarray
    optional_names: tuple
    authority: np.ndarray
    runaway: dict
    t: np.ndarray


@dataclass(frozen=True)
class AxisPeak:
    """The worst peak along one wrench axis: its value, sign, time index and fan subset."""

    peak: float
    sign: float
    time_index: int
    fans: tuple


def worst_peaks(case: Case) -> list[AxisPeak]:
    """Per wrench axis, the largest |total| over time and over every subset of the optional fans.

    For the sign s and axis a: ``max_t s host[t, a] + s fixed[a] + sum_f max(0, s J[f, a])``,
    the larger of the two signs (exact: the fans add and do not depend on time).
    """
    out = []
    for a in range(6):
        best = None
        for s in (1.0, -1.0):
            h = s * case.host[:, a]
            i = int(np.argmax(h)) if h.size else 0
            contrib = s * case.optional[:, a] if case.optional.size else np.zeros(0)
            on = contrib > 0
            val = (
                (float(h[i]) if h.size else 0.0)
                + s * float(case.fixed[a])
                + float(contrib[on].sum())
            )
            names = tuple(n for n, o in zip(case.optional_names, on, strict=True) if o)
            if best is None or val > best.peak:
                best = AxisPeak(val, s, i, names)
        if best.peak < 0:
            best = AxisPeak(0.0, best.sign, best.time_index, best.fans)
        out.append(best)
    return out


def signed_peaks(case: Case) -> np.ndarray:
    """(6, 2) the largest total disturbance along +e_a (column 0) and -e_a (column 1) of each
    wrench axis, over time and every subset of the optional fans (exact, as
    :func:`worst_peaks`); zero where none pushes that way."""
    out = np.zeros((6, 2))
    for a in range(6):
        for j, s in enumerate((1.0, -1.0)):
            h = s * case.host[:, a]
            top = float(h.max()) if h.size else 0.0
            contrib = s * case.optional[:, a] if case.optional.size else np.zeros(0)
            val = top + s * float(case.fixed[a]) + float(contrib[contrib > 0].sum())
            out[a, j] = max(val, 0.0)
    return out


def wrench_at(case: Case, ax: AxisPeak) -> np.ndarray:
    """(6,) the total disturbance at an axis peak's time with its fans."""
    on = np.array([n in ax.fans for n in case.optional_names], dtype=bool)
    extra = case.optional[on].sum(axis=0) if case.optional.size else np.zeros(6)
    host = case.host[ax.time_index] if case.host.size else np.zeros(6)
    return host + case.fixed + extra


def directional_margin(b: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray) -> float:
    """The largest lambda for which the thrusters can cancel ``lambda w`` (a wrench in D).

    ``max lambda`` subject to ``B f = -lambda w`` and ``lo <= f <= hi``: a linear programme on
    the allocation polytope (closed form when B is square and invertible). ``inf`` for w = 0.
    """
    w = np.asarray(w, dtype=float)
    if not np.any(w):
        return math.inf
    m = b.shape[1]
    if m == 6 and abs(np.linalg.det(b)) > 1e-12 * np.abs(b).max() ** 6:
        x = np.linalg.solve(b, -w)  # f per unit lambda
        lam = math.inf
        for xi, lo_i, hi_i in zip(x, lo, hi, strict=True):
            if xi > 1e-300:
                lam = min(lam, hi_i / xi)
            elif xi < -1e-300:
                lam = min(lam, lo_i / xi)
        return max(lam, 0.0)
    from scipy.optimize import linprog

    c = np.zeros(m + 1)
    c[-1] = -1.0
    a_eq = np.hstack([b, w[:, None]])
    res = linprog(
        c,
        A_eq=a_eq,
        b_eq=np.zeros(6),
        bounds=list(zip(lo, hi, strict=True)) + [(0, None)],
        method="highs",
    )
    if res.status == 3:  # unbounded: every multiple is reachable
        return math.inf
    return max(float(res.x[-1]), 0.0) if res.status == 0 else 0.0


HOST_PROPAGATIONS = 0
HOST_KEYS: set = set()
"""Every distinct host part asked for in this process (B7 compares it with the propagations)."""
HOST_MEMO = memo.register(memo.Memo(65536, 256e6))
"""The host parts in a memo of their own: the designs' authority parts (one per design and
point) would otherwise push them out of the program memo's LRU order, and a host part is the
costly one (a host propagation and a drift run)."""
"""How many host parts the screening model has propagated in this process (a counter for the
benchmarks: a distinct host-side point costs one, whatever the designs screened there)."""

AUTHORITY_READS = ("thrusters", "freeflyer", "requirements", "allocation", "cabin.density")
"""What the thrusters' authority and runaway read (:func:`middeck.params.axis_authority`,
:func:`middeck.sim.requirements.runaway`); both are proportional to the cabin air's density."""

JETS = src.BY_NAME["air_jets"]
CABIN_DRAG = src.BY_NAME["cabin_drag"]
AT_HOME = tuple(s for s in src.SOURCES if s.name not in (JETS.name, CABIN_DRAG.name))
"""The sources of the host's part: every source but the jets and the ventilation's drag, which
the screen computes apart (the jets per fan, for the exact subset)."""


def _reads(sources) -> tuple[str, ...]:
    out: list[str] = []
    for s in sources:
        for r in (s.table, *s.reads):
            if r not in out:
                out.append(r)
    return tuple(out)


HOST_READS = _reads(AT_HOME)
"""What the host's part reads: the tables and the declared reads of its sources."""
JET_READS = tuple(r for r in _reads([JETS]) if r != "cabin.density")
"""What the jets read besides the density, to which they are proportional (MODEL.md 13)."""
CABIN_READS = _reads([CABIN_DRAG])
AUTHORITY_KEY_READS = (
    *(r for r in AUTHORITY_READS if r != "cabin.density"),
    "cabin.reference_pressure_psi",
    "cabin.reference_density_kg_m3",
)
"""What the authority at the reference density reads (it is scaled to each point's density)."""


class _Lazy:
    """A point's scenario, built only if a cache misses; its cabin is built cheaply."""

    def __init__(self, screen, overrides):
        self._screen = screen
        self._ov = overrides
        self._full = None
        self._cabin = None

    @property
    def cabin(self):
        if self._cabin is None:
            part = {k: v for k, v in self._ov.items() if k.startswith("cabin.")}
            self._cabin = fast_apply(self._screen.base, part).cabin
        return self._cabin

    @property
    def freeflyer(self):
        if self._full is None:
            part = {k: v for k, v in self._ov.items() if k.startswith("freeflyer.")}
            return fast_apply(self._screen.base, part).freeflyer
        return self._full.freeflyer

    def __getattr__(self, name):
        if self._full is None:
            self._full = self._screen.scenario(self._ov)
        return getattr(self._full, name)


class Screen:
    """The screening model of a base scenario, with caches for the parts that repeat.

    Points are given as overrides of the base. The host's part is cached by the overrides that
    can change it; the jets and the authority are computed once per jet or thruster
    configuration at the reference density and scaled with the density, to which they are
    proportional (jet momentum flux and thruster force both scale with rho, MODEL.md 11, 13).
    """

    def __init__(self, base: Scenario, dt_s: float = 1.0, optional_fans: tuple = ()):
        self.base = base.model_copy(update={"envelope": None})
        self.dt = float(dt_s)
        self.steps = max(1, round(base.simulation.duration_s / self.dt))
        self.optional_fans = tuple(optional_fans)
        # the parts go into the program's memo under what each part reads of the base (so
        # that bases which differ elsewhere, designs of other thrusters, share the host's
        # part) and the overrides that touch it
        b = self.base
        self.tokens = {
            "host": ("screen-host", section_key(b, HOST_READS), self.dt, self.steps),
            "jets": ("screen-jets", section_key(b, JET_READS), self.optional_fans),
            "authority": ("screen-authority", section_key(b, AUTHORITY_KEY_READS)),
            "cabin": ("screen-cabin", section_key(b, (*CABIN_READS, "cabin.density"))),
        }
        self.evaluations = 0

    def scenario(self, overrides: dict) -> Scenario:
        return fast_apply(self.base, overrides)

    # -- the parts
    def host_part(self, overrides: dict) -> tuple[np.ndarray, np.ndarray]:
        """(t (T,), (T, 6)) the host's part at home: every enabled source but the jets and the
        cabin drag, from middeck's own kernel holding the free-flyer at home."""
        key = (*self.tokens["host"], touching(overrides, HOST_READS))
        HOST_KEYS.add(key)
        return HOST_MEMO.get(key, lambda: self._host_part(overrides), lambda v: v[1].nbytes)

    def _host_part(self, overrides: dict) -> tuple[np.ndarray, np.ndarray]:
        rec = self._host_records(overrides)
        w = np.concatenate([rec.src_force.sum(axis=1), rec.src_torque.sum(axis=1)], axis=-1)
        return (np.arange(self.steps + 1) * self.dt, w)

    def host_sources(self, overrides: dict) -> np.ndarray:
        """(T, S, 6) the host's part per source (``middeck.core.sources.NAMES``), not cached:
        what :meth:`host_part` sums, for a verdict's explanation."""
        rec = self._host_records(overrides)
        return np.concatenate([rec.src_force, rec.src_torque], axis=-1)

    def _host_records(self, overrides: dict):
        global HOST_PROPAGATIONS
        HOST_PROPAGATIONS += 1
        s = fast_apply(
            self.scenario(overrides),
            {
                "disturbances.air_jets.enabled": False,
                "disturbances.cabin_drag.enabled": False,
            },
        )
        hs, _ = propagate_host(params.host_config(s), self.steps, self.dt)
        fp = params.flyer_params(s)
        rec = allocate_records(self.steps + 1)
        fault = np.array([FAULT_NONE, 0, -1], dtype=np.int64)
        drift_kernel(
            initial_flyer_state(),
            0,
            self.steps,
            self.dt,
            hs,
            fp,
            1,
            rec,
            fault,
            False,
            True,
        )
        return rec

    def cabin_drag(self, s: Scenario) -> np.ndarray:
        """(6,) the drag of the ventilation on the free-flyer at rest (MODEL.md 11)."""
        if not s.disturbances.cabin_drag.enabled:
            return np.zeros(6)
        ff = s.freeflyer
        v_rel = tuple(0.0 - v for v in s.cabin.ventilation_C_m_s)  # at rest, as the kernel
        f = cabin_drag_kernel(v_rel, s.cabin.density, ff.drag_cd * ff.cabin_drag_area)
        return np.array([*f, 0.0, 0.0, 0.0])

    def jet_part(self, overrides: dict, s: Scenario) -> tuple[np.ndarray, np.ndarray, tuple]:
        """(fixed (6,), optional (F, 6), optional names) of the jets at home, at s's density."""
        rho = s.cabin.density
        fixed, optional, names = memo.MEMO.get(
            (*self.tokens["jets"], touching(overrides, JET_READS)),
            lambda: self._jet_part(s, rho),
        )
        return fixed * rho, optional * rho, names

    def _jet_part(self, s: Scenario, rho: float):
        jets = s.disturbances.air_jets
        fixed = np.zeros(6)
        optional = []
        names = []
        if jets.enabled:
            known = {f.name for f in jets.fans}
            opt = [n for n in self.optional_fans if n in known]
            for name in opt:
                optional.append(self._jets_of(s, [name], False) / rho)
                names.append(name)
            fixed_fans = [n for n in jets.fans_on if n not in opt]
            fixed = self._jets_of(s, fixed_fans, True) / rho
        return (fixed, np.array(optional).reshape(-1, 6), tuple(names))

    @staticmethod
    def _jets_of(s: Scenario, fans: list, extra: bool) -> np.ndarray:
        ov = {"disturbances.air_jets.fans_on": list(fans)}
        if not extra:
            ov["disturbances.air_jets.extra_jets"] = []
        p = params.flyer_params(fast_apply(s, ov))
        f, t = jets_at((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), p)
        return np.array([*f, *t])

    def authority(self, overrides: dict, s: Scenario) -> tuple[np.ndarray, dict, tuple]:
        """(authority (6,), runaway dict, (B, lo, hi)) at s's density."""
        scale = params.density_ratio(s)

        def at_reference():
            ref = fast_apply(s, {"cabin.pressure_psi": s.cabin.reference_pressure_psi})
            lo, hi = params.thruster_bounds(ref)
            return (
                params.axis_authority(ref),
                rq.runaway(ref),
                (params.allocation_map(ref), lo, hi),
            )

        auth, run, (b, lo, hi) = memo.MEMO.get(
            (*self.tokens["authority"], touching(overrides, AUTHORITY_KEY_READS)), at_reference
        )
        energy = run["impact_energy_J"] * scale
        runaway = {
            **run,
            "max_net_force_N": run["max_net_force_N"] * scale,
            "impact_energy_J": energy,
            "impact_speed_m_s": math.sqrt(2.0 * energy / s.freeflyer.mass_kg),
            "ok": bool(energy <= run["limit_J"]),
        }
        return auth * scale, runaway, (b, lo * scale, hi * scale)

    # -- one case
    def _disturbance(self, overrides: dict, s):
        """(t, host, fixed, optional, names, peaks) of a point; cached, since points that differ
        only in the thrusters (a failed nozzle, ...) share their disturbance."""
        key = (
            self.tokens["host"],
            self.tokens["jets"],
            self.tokens["cabin"],
            touching(overrides, HOST_READS),
            touching(overrides, JET_READS),
            touching(overrides, (*CABIN_READS, "cabin.density")),
        )

        def make():
            t, host = self.host_part(overrides)
            fixed, optional, names = self.jet_part(overrides, s)
            fixed = fixed + self.cabin_drag(s)
            case = Case(host, fixed, optional, names, np.zeros(6), {}, t)
            return (case, worst_peaks(case))

        return memo.MEMO.get(("screen-disturbance", key), make)

    def loads(self, overrides: dict) -> np.ndarray:
        """(6, 2) [N, N m] the disturbance along +-e_a at a point, divided by its density
        ratio: the pure force and torque authority at the reference density that the thrusters
        need for a margin of 1 there (:func:`signed_peaks`; the authority scales with the
        density)."""
        s = _Lazy(self, overrides)
        dist, _ = self._disturbance(overrides, s)
        return signed_peaks(dist) / params.density_ratio(s)

    def case(self, overrides: dict) -> Case:
        """The screened case at a point given as overrides of the base."""
        return self.values(overrides)[2]

    def values(self, overrides: dict) -> tuple[dict, list[AxisPeak], Case]:
        """Screened requirement values at a point: the six axis margins and the runaway energy,
        with the axis peaks and the case."""
        self.evaluations += 1
        s = _Lazy(self, overrides)
        dist, peaks = self._disturbance(overrides, s)
        auth, runaway, _ = self.authority(overrides, s)
        case = Case(
            dist.host, dist.fixed, dist.optional, dist.optional_names, auth, runaway, dist.t
        )
        out = {}
        for key, ax, a in zip(AXIS_KEYS, peaks, auth, strict=True):
            out[key] = math.inf if ax.peak <= 0 else float(a / ax.peak)
        out["runaway_energy"] = runaway["impact_energy_J"]
        return out, peaks, case
