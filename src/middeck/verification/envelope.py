"""The operating envelope: scenario keys made into dimensions, as data.

An ``[envelope]`` table (in a scenario, or a file of its own given with ``--envelope``) lists
dimensions by their dotted scenario key, plus a few search settings::

    [envelope]
    seeds = 3                                   # seeds per confirmation candidate
    confirm = 3                                 # worst candidates per requirement confirmed
    "orbit.altitude_km" = {low = 200, high = 450}                     # a range
    "orbit.noon_time_s" = {low = 0, high = 5400}                      # time of day
    "host.attitude.euler321_deg" = {low = [-5, -8, -3], high = [3, 2, 3]}   # per component
    "cabin.ventilation_C_m_s" = {direction = [1, 0, 0], low = 0.076, high = 0.203}
    "disturbances.air_jets.model" = ["momentum", "heald1997"]         # a set of values
    "disturbances.air_jets.fans_on" = {subset_of = ["F1", "F5", "A5"]}  # any subset
    "thrusters.failed" = {any_one_of = ["PM1-1", "PM2-1"]}            # none or any one
    [[envelope."host.attitude"]]                                      # a set of tables
    forward_surface = 1
    earth_surface = 4

Ranges and vector ranges are continuous (searched); sets, ``any_one_of`` and tables are
discrete (enumerated); ``subset_of`` is the fans' subset, chosen exactly per requirement from the
sign of each fan's contribution. A vector range is given in the key's own unit. Every dimension
is validated against the scenario schema at its corners before anything runs, and an error names
the key: ``envelope."orbit.altitude_km".high: ...``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core.sources import HOST_STATE
from ..scenario.errors import split_path
from ..scenario.keys import touching
from ..scenario.loader import ScenarioError, check_step, parse_toml
from ..scenario.schema import Scenario

SETTINGS = {
    "seeds": (int, 1, 50, 3, "seeds per confirmation candidate; noisy requirements take the worst"),
    "confirm": (int, 1, 20, 3, "worst candidates per requirement confirmed in closed loop"),
    "popsize": (int, 4, 50, 8, "differential evolution: population per continuous dimension"),
    "maxiter": (int, 1, 200, 15, "differential evolution: generations"),
    "search_seed": (int, 0, 2**31 - 1, 0, "seed of the search"),
    "screen_dt_s": (float, 0.05, 60.0, 2.0, "[s] sampling of the screening model's host series"),
    "step": (str, None, None, "x=0.5", "the step manoeuvre confirmed for the settling target"),
}
"""Envelope settings: (type, low, high, default, meaning)."""


FANS_KEY = "disturbances.air_jets.fans_on"


class EnvelopeError(ScenarioError):
    """An envelope that cannot be searched; one line naming the key."""


@dataclass(frozen=True)
class Dimension:
    """One dimension of the envelope.

    key : the dotted scenario key.
    kind : ``range``, ``vector``, ``direction`` (continuous); ``choice``, ``subset`` (discrete).
    low, high : bounds of the continuous coordinates (one per component for a vector).
    options : the discrete values (each an override value), or the subset's candidate names.
    direction : the unit direction of a ``direction`` dimension.
    fixed : for a subset, the names that stay on whatever the subset (the scenario's own).
    """

    key: str
    kind: str
    low: tuple = ()
    high: tuple = ()
    options: tuple = ()
    direction: tuple = ()
    fixed: tuple = ()

    @property
    def continuous(self) -> bool:
        return self.kind in ("range", "vector", "direction")

    @property
    def host_side(self) -> bool:
        """True when the key changes the host's motion (:data:`middeck.core.sources.HOST_STATE`):
        the search treats those dimensions as the outer ones; the others change only the
        free-flyer's side. (What each cached part reads is declared apart, by its sources.)"""
        return bool(touching({self.key: None}, HOST_STATE))

    @property
    def width(self) -> int:
        """Number of continuous coordinates."""
        return len(self.low) if self.continuous else 0

    def overrides(self, value) -> dict:
        """Scenario overrides for one value: coordinates (continuous) or an option index."""
        if self.kind == "range":
            return {self.key: float(value[0])}
        if self.kind == "vector":
            return {self.key: [float(v) for v in value]}
        if self.kind == "direction":
            return {self.key: [float(value[0]) * c for c in self.direction]}
        if self.kind == "subset":
            return {self.key: [*self.fixed, *(n for n in self.options if n in value)]}
        return flatten(self.key, self.options[value])


def flatten(key: str, value) -> dict:
    """A table value as dotted overrides (``host.attitude = {mode = ...}`` -> one per field)."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(flatten(f"{key}.{k}", v))
        return out
    return {key: value}


@dataclass(frozen=True)
class Envelope:
    """The parsed envelope: its dimensions and search settings."""

    dimensions: tuple[Dimension, ...]
    settings: dict = field(default_factory=dict)

    def __getattr__(self, name):
        if name in SETTINGS:
            return self.settings.get(name, SETTINGS[name][3])
        raise AttributeError(name)

    @property
    def continuous(self) -> tuple[Dimension, ...]:
        return tuple(d for d in self.dimensions if d.continuous)

    @property
    def bounds(self) -> list[tuple[float, float]]:
        out = []
        for d in self.continuous:
            out.extend(zip(d.low, d.high, strict=True))
        return out

    def discrete(self, host_side: bool) -> tuple[Dimension, ...]:
        return tuple(d for d in self.dimensions if d.kind == "choice" and d.host_side == host_side)

    @property
    def subset(self) -> Dimension | None:
        return next((d for d in self.dimensions if d.kind == "subset"), None)

    def combos(self, host_side: bool) -> list[tuple[int, ...]]:
        """Every combination of the discrete dimensions of one side (option indices)."""
        dims = self.discrete(host_side)
        return list(itertools.product(*(range(len(d.options)) for d in dims)))

    def point_overrides(self, x, outer=(), inner=(), subset=None) -> dict:
        """The overrides of a point: continuous coordinates x, the host-side (outer) and
        free-flyer-side (inner) option indices, and the fans of a subset."""
        ov = {}
        i = 0
        for d in self.continuous:
            ov.update(d.overrides(x[i : i + d.width]))
            i += d.width
        for d, k in zip(self.discrete(True), outer, strict=True):
            ov.update(d.overrides(k))
        for d, k in zip(self.discrete(False), inner, strict=True):
            ov.update(d.overrides(k))
        if subset is not None and self.subset is not None:
            ov.update(self.subset.overrides(subset))
        return ov

    def nominal_point(self, scenario: Scenario) -> np.ndarray:
        """The scenario's own values of the continuous coordinates, clipped into the bounds."""
        data = scenario.to_dict()
        out = []
        for d in self.continuous:
            v = _lookup(data, d.key)
            if d.kind == "range":
                vals = [v]
            elif d.kind == "vector":
                vals = list(v)
            else:
                vals = [float(np.dot(v, d.direction))]
            for c, lo, hi in zip(vals, d.low, d.high, strict=True):
                out.append(min(max(float(c), lo), hi))
        return np.array(out, dtype=float)

    def size_text(self) -> str:
        parts = []
        for d in self.dimensions:
            if d.kind == "subset":
                parts.append(f"{d.key}: any subset of {len(d.options)}")
            elif d.kind == "choice":
                parts.append(f"{d.key}: {len(d.options)} values")
            else:
                spans = ", ".join(f"{a:g}..{b:g}" for a, b in zip(d.low, d.high, strict=True))
                parts.append(f"{d.key}: {spans}")
        return "; ".join(parts)


def _lookup(data: dict, key: str):
    node: Any = data
    for part in split_path(key):
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                return None
        elif not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _where(key: str, sub: str = "") -> str:
    return f'envelope."{key}"' + (f".{sub}" if sub else "")


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _dimension(key: str, spec) -> Dimension:
    if isinstance(spec, list):
        if not spec:
            raise EnvelopeError(_where(key), "give at least one value")
        return Dimension(key, "choice", options=tuple(spec))
    if not isinstance(spec, dict):
        raise EnvelopeError(
            _where(key),
            "expected {low, high}, {low, high, direction}, {subset_of}, {any_one_of} or a "
            f"list of values (got {type(spec).__name__})",
        )
    keys = set(spec)
    if keys == {"subset_of"}:
        names = spec["subset_of"]
        if key != FANS_KEY:
            raise EnvelopeError(_where(key, "subset_of"), f"subsets are searched for {FANS_KEY}")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise EnvelopeError(_where(key, "subset_of"), "expected a list of fan names")
        if len(set(names)) != len(names):
            raise EnvelopeError(_where(key, "subset_of"), "names must be distinct")
        return Dimension(key, "subset", options=tuple(names))
    if keys == {"any_one_of"}:
        names = spec["any_one_of"]
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise EnvelopeError(_where(key, "any_one_of"), "expected a list of names")
        return Dimension(key, "choice", options=((),) + tuple([n] for n in names))
    if keys in ({"low", "high"}, {"low", "high", "direction"}):
        lo, hi = spec["low"], spec["high"]
        if "direction" in keys:
            d = spec["direction"]
            if not (isinstance(d, list) and len(d) == 3 and all(_number(c) for c in d)):
                raise EnvelopeError(_where(key, "direction"), "expected three numbers")
            n = math.sqrt(sum(c * c for c in d))
            if not 1e-9 < n < 1e9:
                raise EnvelopeError(_where(key, "direction"), "must be a non-zero direction")
            if not (_number(lo) and _number(hi)):
                raise EnvelopeError(_where(key), "low and high must be numbers (a magnitude)")
            if lo > hi:
                raise EnvelopeError(_where(key), f"low ({lo}) must not exceed high ({hi})")
            return Dimension(
                key, "direction", (float(lo),), (float(hi),), direction=tuple(c / n for c in d)
            )
        if _number(lo) and _number(hi):
            if lo > hi:
                raise EnvelopeError(_where(key), f"low ({lo}) must not exceed high ({hi})")
            return Dimension(key, "range", (float(lo),), (float(hi),))
        if isinstance(lo, list) and isinstance(hi, list):
            if len(lo) != len(hi) or not lo or not all(_number(c) for c in lo + hi):
                raise EnvelopeError(_where(key), "low and high must be number lists of one length")
            for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
                if a > b:
                    raise EnvelopeError(_where(key, f"low[{i}]"), f"{a} exceeds high[{i}] = {b}")
            return Dimension(key, "vector", tuple(map(float, lo)), tuple(map(float, hi)))
        raise EnvelopeError(_where(key), "low and high must both be numbers or both be lists")
    raise EnvelopeError(
        _where(key),
        f"unknown fields {sorted(keys)}; expected {{low, high}}, {{low, high, direction}}, "
        "{subset_of} or {any_one_of}",
    )


def parse(table: dict, scenario: Scenario) -> Envelope:
    """Parse and validate an envelope table against the scenario it applies to.

    Raises :class:`EnvelopeError` (one line naming the key) for a malformed table, an unknown
    key, or a value the scenario schema refuses at any corner of the envelope.
    """
    if not isinstance(table, dict):
        raise EnvelopeError("envelope", "expected a table")
    settings = {}
    dims = []
    for key, spec in table.items():
        if key in SETTINGS:
            typ, lo, hi, _, _ = SETTINGS[key]
            ok = isinstance(spec, typ) and not isinstance(spec, bool)
            if typ is float:
                ok = _number(spec)
            if not ok or (lo is not None and not lo <= spec <= hi):
                rng = f" in {lo}..{hi}" if lo is not None else ""
                what = f"expected a {typ.__name__}{rng} (got {spec!r})"
                raise EnvelopeError(f"envelope.{key}", what)
            settings[key] = float(spec) if typ is float else spec
            continue
        if "." not in key:
            raise EnvelopeError(
                f"envelope.{key}",
                f"unknown setting; settings are {sorted(SETTINGS)}, dimensions are dotted "
                'scenario keys such as "orbit.altitude_km"',
            )
        dims.append(_dimension(key, spec))
    if sum(d.kind == "subset" for d in dims) > 1:
        raise EnvelopeError("envelope", "at most one subset_of dimension")
    on = scenario.disturbances.air_jets.fans_on
    dims = [
        replace(d, fixed=tuple(n for n in on if n not in d.options)) if d.kind == "subset" else d
        for d in dims
    ]
    env = Envelope(tuple(dims), settings)
    _check_against(env, scenario)
    if env.step:
        from ..sim.run import parse_step

        try:
            check_step(scenario, parse_step(env.step), "envelope.step")
        except ScenarioError as exc:
            raise EnvelopeError("envelope.step", exc.message) from None
        except ValueError as exc:
            raise EnvelopeError("envelope.step", str(exc)) from None
    return env


def _check_against(env: Envelope, scenario: Scenario) -> None:
    """Every corner and every option must be a valid scenario (the error names the key)."""
    base = scenario.model_copy(update={"envelope": None})
    for d in env.dimensions:
        if d.continuous:
            trials = [("low", d.low), ("high", d.high)]
        elif d.kind == "subset":
            trials = [("subset_of", tuple(d.options))]
        else:
            trials = [(f"[{i}]", i) for i in range(len(d.options))]
        for where, value in trials:
            try:
                base.with_overrides(d.overrides(value))
            except ScenarioError as exc:
                raise EnvelopeError(_where(d.key, where.strip(".")), str(exc)) from None


def load_file(path: str | Path, scenario: Scenario) -> Envelope:
    """An envelope from its own TOML file: an ``[envelope]`` table, or the file's top level."""
    from ..io.read import ReadError, read_text

    try:
        text = read_text(path, "envelope file")
    except ReadError as exc:
        raise EnvelopeError("--envelope", f"{path}: {exc}") from None
    try:  # the scenario files' guarded parse: huge integers, deep nesting, a line number
        data = parse_toml(text, str(path))
    except ScenarioError as exc:
        raise EnvelopeError("--envelope", f"{path}: {exc}") from None
    return parse(data.get("envelope", data), scenario)


def of_scenario(scenario: Scenario) -> Envelope | None:
    """The scenario's own ``[envelope]``, parsed, or None."""
    if scenario.envelope is None:
        return None
    return parse(scenario.envelope.model_dump(mode="json"), scenario)
