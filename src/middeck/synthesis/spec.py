"""The design problem as data: a ``[design]`` table of variables, an objective and settings.

::

    [design]
    objective = "thrust"           # "power", "nozzle_area", "thrust", or weights {power = 1.0}
    min_margin = 1.0               # the authority margin to hold (default: requirements)
    max_iterations = 8             # outer approximation: searches of the envelope
    tolerance = 1e-3               # relative, on the objective and on the worst violation
    seed = 0
    [design.variables]
    thrust_scale = {keys = ["thrusters.units[*].force_scale"], low = 0.5, high = 4.0, scale = true}
    fan_speed = {keys = ["thrusters.air_system.fan.speed_rpm"], low = 2000, high = 5000}
    fans = {keys = ["thrusters.air_system.fan.count"], low = 1, high = 3, integer = true}
    valve = {keys = ["thrusters.air_system.valve.kind"], values = ["wedge", "flap"]}

A variable sets every one of its ``keys`` to its value (``scale = true``: to the base value times
it); ``[*]`` stands for every index of the list in the base scenario, so one variable can drive a
common scale on all thrusters. A number range is continuous, ``integer = true`` makes it an
integer range, ``values`` a set. The variable ``home`` ``{keys = ["host.home_structural_in"], ...}``
moves the home point; the cabin box, the jets and the air field stay where they are in the host
(the cabin's anchor is pinned to the base's home).

Every variable is checked against the scenario schema at its bounds (each end, every value)
before anything runs; an error is one line naming the key (``design.variables.fans.high: ...``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..core.constants import INCH
from ..scenario.errors import ScenarioError, split_path
from ..scenario.schema import Scenario

OBJECTIVES = ("power", "nozzle_area", "thrust")
"""What a design may minimise: the air system's electrical power with every valve at neutral
[W] (plenum model), its total fully open nozzle area [m^2] (plenum model), or the thrusters'
summed full-on force at the reference density [N]."""

SETTINGS = {
    "objective": None,
    "min_margin": (float, 0.01, 100.0, None, "authority margin to hold (default: requirements)"),
    "max_iterations": (int, 1, 50, 8, "outer approximation: envelope searches at most"),
    "tolerance": (float, 1e-9, 0.5, 1e-3, "relative tolerance on the objective and violation"),
    "seed": (int, 0, 2**31 - 1, 0, "seed of the optimiser (differential evolution)"),
    "tighten": (float, 0.0, 1.0, 0.1, "share added to a screened margin a confirmation fails"),
}
"""Design settings: (type, low, high, default, meaning); ``objective`` is checked apart."""


class DesignError(ScenarioError):
    """A design table that cannot be solved; one line naming the key."""


@dataclass(frozen=True)
class Variable:
    """One design variable.

    name : its name in ``[design.variables]``.
    keys : the dotted scenario keys it sets (``[*]`` expanded).
    kind : ``range``, ``integer`` or ``choice``.
    low, high : bounds (range, integer). values : the options (choice).
    scale : each key is set to its base value times the variable.
    base : the base scenario's values of the keys (for ``scale``).
    """

    name: str
    keys: tuple[str, ...]
    kind: str
    low: float = 0.0
    high: float = 0.0
    values: tuple = ()
    scale: bool = False
    base: tuple = ()

    @property
    def continuous(self) -> bool:
        return self.kind == "range"

    def overrides(self, value) -> dict:
        """The scenario overrides for one value of the variable."""
        if self.kind == "choice":
            return {k: value for k in self.keys}
        v = int(round(value)) if self.kind == "integer" else float(value)
        if self.scale:
            return {k: _scaled(b, v) for k, b in zip(self.keys, self.base, strict=True)}
        return {k: v for k in self.keys}

    def present(self) -> float | object:
        """The base scenario's value of the variable (1 for a scale)."""
        if self.scale:
            return 1.0
        return self.base[0] if self.base else None


def _scaled(base, v):
    if isinstance(base, list | tuple):
        return [float(b) * v for b in base]
    return float(base) * v


@dataclass(frozen=True)
class DesignSpec:
    """The parsed design problem: variables, objective weights and settings."""

    variables: tuple[Variable, ...]
    objective: dict = field(default_factory=dict)  # name -> weight
    settings: dict = field(default_factory=dict)

    def __getattr__(self, name):
        if name in SETTINGS and SETTINGS[name] is not None:
            return self.settings.get(name, SETTINGS[name][3])
        raise AttributeError(name)

    @property
    def continuous(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.continuous)

    @property
    def discrete(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if not v.continuous)

    def overrides(self, x_cont, combo=()) -> dict:
        """Scenario overrides of a design: continuous values and discrete option indices."""
        ov: dict = {}
        for v, x in zip(self.continuous, x_cont, strict=True):
            ov.update(v.overrides(x))
        for v, k in zip(self.discrete, combo, strict=True):
            ov.update(v.overrides(v.values[k] if v.kind == "choice" else v.values[k]))
        return ov

    def combos(self) -> list[tuple[int, ...]]:
        """Every combination of the discrete variables' options (indices)."""
        import itertools

        return list(itertools.product(*(range(len(v.values)) for v in self.discrete)))

    def describe(self, x_cont, combo=()) -> dict:
        """``{variable name: value}`` of a design."""
        out = {v.name: float(x) for v, x in zip(self.continuous, x_cont, strict=True)}
        for v, k in zip(self.discrete, combo, strict=True):
            out[v.name] = v.values[k]
        return out


def _where(name: str, sub: str = "") -> str:
    return f"design.variables.{name}" + (f".{sub}" if sub else "")


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _lookup(data, key: str):
    node = data
    for part in split_path(key):
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise KeyError(key)
        elif not isinstance(node, dict) or part not in node:
            raise KeyError(key)
        node = node[part]
    return node


def _expand(key: str, data: dict, where: str) -> list[str]:
    """A key with ``[*]`` as every index of that list in the base scenario."""
    if "[*]" not in key:
        return [key]
    head, _, tail = key.partition("[*]")
    try:
        items = _lookup(data, head)
    except KeyError:
        raise DesignError(where, f"{head!r} is not a list of the scenario") from None
    if not isinstance(items, list) or not items:
        raise DesignError(where, f"{head!r} is not a list of the scenario")
    out = []
    for i in range(len(items)):
        out.extend(_expand(f"{head}[{i}]{tail}", data, where))
    return out


def _variable(name: str, spec, data: dict) -> Variable:
    where = _where(name)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise DesignError(where, "a variable's name is a word (letters, digits, _)")
    if not isinstance(spec, dict):
        raise DesignError(where, "expected a table {keys = [...], low, high} or {keys, values}")
    allowed = {"keys", "low", "high", "integer", "scale", "values"}
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise DesignError(where, f"unknown fields {unknown}; allowed: {sorted(allowed)}")
    keys = spec.get("keys")
    if isinstance(keys, str):
        keys = [keys]
    if not isinstance(keys, list) or not keys or not all(isinstance(k, str) for k in keys):
        raise DesignError(_where(name, "keys"), "expected a list of dotted scenario keys")
    expanded: list[str] = []
    for k in keys:
        if k.split(".")[0] in ("design", "envelope", "name", "description"):
            raise DesignError(_where(name, "keys"), f"{k!r} is not a setting of the design")
        for e in _expand(k, data, _where(name, "keys")):
            if e in expanded:
                raise DesignError(_where(name, "keys"), f"{e!r} is named twice")
            expanded.append(e)
    scale = spec.get("scale", False)
    integer = spec.get("integer", False)
    if not isinstance(scale, bool) or not isinstance(integer, bool):
        raise DesignError(where, "scale and integer are true or false")
    base = []
    for k in expanded:
        try:
            base.append(_lookup(data, k))
        except KeyError:
            if scale:
                raise DesignError(_where(name, "keys"), f"{k!r} has no value to scale") from None
            base.append(None)
    if "values" in spec:
        values = spec["values"]
        if set(spec) - {"keys", "values"}:
            raise DesignError(where, "a set of values takes no low, high, integer or scale")
        if not isinstance(values, list) or not values:
            raise DesignError(_where(name, "values"), "give at least one value")
        return Variable(name, tuple(expanded), "choice", values=tuple(values), base=tuple(base))
    lo, hi = spec.get("low"), spec.get("high")
    if not (_number(lo) and _number(hi)):
        raise DesignError(where, "low and high must be numbers (or give values = [...])")
    if lo > hi:
        raise DesignError(where, f"low ({lo}) must not exceed high ({hi})")
    if scale:
        for k, b in zip(expanded, base, strict=True):
            flat = b if isinstance(b, list) else [b]
            if not all(_number(x) for x in flat):
                raise DesignError(_where(name, "keys"), f"{k!r} is not a number to scale")
    if integer:
        if lo != int(lo) or hi != int(hi):
            raise DesignError(where, "an integer variable needs whole low and high")
        values = tuple(range(int(lo), int(hi) + 1))
        if len(values) > 1000:
            raise DesignError(where, "an integer variable takes at most 1000 values")
        return Variable(
            name, tuple(expanded), "integer", lo, hi, values=values, scale=scale, base=tuple(base)
        )
    return Variable(
        name, tuple(expanded), "range", float(lo), float(hi), scale=scale, base=tuple(base)
    )


def _objective(spec, scenario: Scenario) -> dict:
    plenum = scenario.thrusters.model == "plenum"
    if spec is None:
        return {"power": 1.0} if plenum else {"thrust": 1.0}
    if isinstance(spec, str):
        spec = {spec: 1.0}
    if not isinstance(spec, dict) or not spec:
        raise DesignError(
            "design.objective", f"expected one of {', '.join(OBJECTIVES)} or a table of weights"
        )
    out = {}
    for name, w in spec.items():
        if name not in OBJECTIVES:
            raise DesignError("design.objective", f"unknown {name!r}; allowed: {list(OBJECTIVES)}")
        if not _number(w) or w <= 0:
            raise DesignError(f"design.objective.{name}", "a weight is a number above 0")
        if name in ("power", "nozzle_area") and not plenum:
            raise DesignError(
                "design.objective",
                f"{name!r} is an output of the air system: it needs thrusters.model = 'plenum'",
            )
        out[name] = float(w)
    return out


def parse(table: dict, scenario: Scenario) -> DesignSpec:
    """Parse and check a design table against the scenario it applies to.

    Raises :class:`DesignError` (one line naming the key) for a malformed table, an unknown
    key, or a value the scenario schema refuses at an end of a variable's range or at one of its
    values (each variable on its own, the others at the base).
    """
    if not isinstance(table, dict):
        raise DesignError("design", "expected a table")
    data = scenario.to_dict()
    settings = {}
    for key, val in table.items():
        if key in ("variables", "objective"):
            continue
        if key not in SETTINGS:
            raise DesignError(
                f"design.{key}", f"unknown setting; allowed: {sorted({*SETTINGS, 'variables'})}"
            )
        typ, lo, hi, _, _ = SETTINGS[key]
        ok = _number(val) if typ is float else isinstance(val, int) and not isinstance(val, bool)
        if not ok or not lo <= val <= hi:
            what = f"expected a {typ.__name__} in {lo}..{hi} (got {val!r})"
            raise DesignError(f"design.{key}", what)
        settings[key] = typ(val)
    variables = table.get("variables")
    if not isinstance(variables, dict) or not variables:
        raise DesignError("design.variables", "give at least one design variable")
    vs = tuple(_variable(n, s, data) for n, s in variables.items())
    seen: dict[str, str] = {}
    for v in vs:
        for k in v.keys:
            if k in seen:
                raise DesignError(_where(v.name, "keys"), f"{k!r} is also set by {seen[k]!r}")
            seen[k] = v.name
    spec = DesignSpec(vs, _objective(table.get("objective"), scenario), settings)
    _check_against(spec, scenario)
    return spec


def _check_against(spec: DesignSpec, scenario: Scenario) -> None:
    """Every end and every value of each variable must give a valid scenario."""
    base = scenario.model_copy(update={"envelope": None, "design": None})
    for v in spec.variables:
        if v.kind == "choice":
            trials = [(f"values[{i}]", x) for i, x in enumerate(v.values)]
        else:
            trials = [("low", v.low), ("high", v.high)]
        for where, x in trials:
            try:
                with_design(base, v.overrides(x))
            except ScenarioError as exc:
                raise DesignError(_where(v.name, where), f"{exc.key}: {exc.message}") from None


HOME_KEYS = ("host.home_structural_in", "host.home_structural_m")


def with_design(base: Scenario, overrides: dict) -> Scenario:
    """The base with a design's overrides; a design that moves the home point pins the cabin's
    anchor to the base's home first, so that the cabin box, the jets and an air field stay where
    they are in the host (docs/design.md)."""
    ov = dict(overrides)
    if any(k in HOME_KEYS for k in ov) and base.host.cabin_anchor_structural_in is None:
        home_in = np.asarray(base.host.point_m("home")) / INCH
        ov = {"host.cabin_anchor_structural_in": [float(c) for c in home_in], **ov}
    return base.with_overrides(ov)


def of_scenario(scenario: Scenario) -> DesignSpec | None:
    """The scenario's own ``[design]``, parsed, or None."""
    if scenario.design is None:
        return None
    return parse(scenario.design.model_dump(mode="json"), scenario)


def load_file(path, scenario: Scenario) -> DesignSpec:
    """A design from its own TOML file: a ``[design]`` table, or the file's top level."""
    from ..io.read import ReadError, read_text
    from ..scenario.loader import parse_toml

    try:
        text = read_text(path, "design file")
    except ReadError as exc:
        raise DesignError("--design", f"{path}: {exc}") from None
    try:
        data = parse_toml(text, str(path))
    except ScenarioError as exc:
        raise DesignError("--design", f"{path}: {exc}") from None
    return parse(data.get("design", data), scenario)
