"""Sweep files: a base scenario, fixed overrides, grids and random distributions.

A sweep file is TOML::

    base = "dice-shuttle-1997"        # a preset, or a scenario file relative to this file
    runs = 100                        # runs per grid point (random draws and noise seeds differ)
    seed = 2026                       # master seed: every run's draws and noise derive from it
    block_size = 25                   # runs per task (and per Zarr chunk)
    record = ["position"]             # time series to store (may be empty)
    record_every = 10
    step = "x=0.5"                    # optional manoeuvre of every run

    [set]                             # overrides for every run
    "simulation.duration_s" = 420.0

    [grid]                            # the Cartesian product of these values
    "orbit.altitude_km" = [200.0, 300.0, 400.0]

    [random]                          # one draw per run
    "cabin.pressure_psi" = {dist = "uniform", low = 10.2, high = 14.7}
    "control.tuning.position_bandwidth_rad_s" = {dist = "normal", mean = 0.4, std = 0.04}
    "host.attitude.earth_surface" = {dist = "choice", values = [3, 4]}
    "disturbances.air_jets.fans_on" = {dist = "subset", values = ["F1", "F5", "A5"], p = 0.5}

Run i belongs to grid point ``i // runs``. Its random draws come from
``SeedSequence(seed, spawn_key=(i, 1))`` and its noise seed from ``spawn_key=(i, 0)``, so a run's
values depend only on the sweep file and its index: not on the block size, the worker count or
the order in which runs finish.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..scenario.errors import ScenarioError, first_error, split_path
from ..scenario.errors import _got as _got
from ..scenario.loader import (
    _parse_toml,
    _read_tables,
    _resolve,
    apply_overrides,
    list_presets,
    read_named_toml,
    validate,
)
from ..scenario.schema import Float, Int, Scenario, Str

MAX_TOTAL_RUNS = 10**7
"""Most runs of one sweep (grid points x runs)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Uniform(_Strict):
    dist: Literal["uniform"]
    low: Float
    high: Float

    @model_validator(mode="after")
    def _ordered(self):
        if self.low > self.high:
            raise ValueError(f"@high@ must be >= low (got low = {self.low}, high = {self.high})")
        if not math.isfinite(self.high - self.low):
            raise ValueError("@high@ high - low must be a finite number")
        return self


class Normal(_Strict):
    dist: Literal["normal"]
    mean: Float
    std: Float = Field(gt=0, le=1e100)


class Choice(_Strict):
    dist: Literal["choice"]
    values: list[Any] = Field(min_length=1, max_length=100000)


class Subset(_Strict):
    dist: Literal["subset"]
    values: list[Any] = Field(min_length=1, max_length=1000)
    p: Float = Field(0.5, ge=0.0, le=1.0)


Distribution = Annotated[Uniform | Normal | Choice | Subset, Field(discriminator="dist")]


class SweepSpec(_Strict):
    """A validated sweep file."""

    base: Str = Field(description="preset name, or a .toml scenario file relative to this file")
    runs: Int = Field(1, ge=1, le=MAX_TOTAL_RUNS, description="runs per grid point")
    seed: Int = Field(0, ge=0, le=2**63 - 1, description="master seed")
    block_size: Int = Field(25, ge=1, le=10**5, description="runs per task and Zarr chunk")
    record: list[Str] = Field(default_factory=list, description="time series to store")
    record_every: Int = Field(10, ge=1, le=10**7, description="store every k-th step")
    step: Str | None = Field(None, description="reference step of every run, e.g. 'x=0.5'")
    set: dict[str, Any] = Field(default_factory=dict, description="overrides for every run")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="values to combine")
    random: dict[str, Distribution] = Field(default_factory=dict, description="per-run draws")

    @model_validator(mode="after")
    def _recordable(self):
        from ..sim.batch import RECORDABLE, WHEEL_RECORDS

        allowed = [n for n in RECORDABLE if n not in WHEEL_RECORDS]
        for i, name in enumerate(self.record):
            if name not in allowed:
                raise ValueError(
                    f"@record[{i}]@ cannot record {name!r} in a sweep; allowed: {allowed}"
                )
        return self

    @field_validator("grid")
    @classmethod
    def _grid(cls, v):
        for key, values in v.items():
            split_path(key)
            if not values:
                raise ValueError(f"@{key}@ needs at least one value")
        return v

    @model_validator(mode="after")
    def _size(self):
        if self.total_runs > MAX_TOTAL_RUNS:
            raise ValueError(
                f"@runs@ {self.grid_points} grid points x {self.runs} runs = {self.total_runs} "
                f"runs; at most {MAX_TOTAL_RUNS:.0e} in one sweep"
            )
        return self

    @property
    def grid_points(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) if self.grid else 1

    @property
    def total_runs(self) -> int:
        return self.grid_points * self.runs

    @property
    def keys(self) -> list[str]:
        """The swept keys, grid first then random."""
        return list(self.grid) + [k for k in self.random if k not in self.grid]

    def fingerprint(self, base: dict | None = None) -> str:
        """A hash of the sweep and of its resolved base scenario (``--resume`` compares it)."""
        what = {"sweep": self.model_dump(mode="json"), "base": base}
        return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[
            :16
        ]


def _seed_sequence(master: int, index: int, stream: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(master, spawn_key=(index, stream))


def run_seed(spec: SweepSpec, index: int) -> int:
    """The noise seed of run ``index`` (a non-negative int below 2**63)."""
    return int(_seed_sequence(spec.seed, index, 0).generate_state(1, dtype=np.uint64)[0] >> 1)


def draw(dist, rng: np.random.Generator):
    if isinstance(dist, Uniform):
        return float(rng.uniform(dist.low, dist.high))
    if isinstance(dist, Normal):
        return float(rng.normal(dist.mean, dist.std))
    if isinstance(dist, Choice):
        return dist.values[int(rng.integers(len(dist.values)))]
    keep = rng.random(len(dist.values)) < dist.p
    return [v for v, k in zip(dist.values, keep, strict=True) if k]


def run_overrides(spec: SweepSpec, index: int) -> dict:
    """The swept values of run ``index`` (grid and random), as dotted-path overrides."""
    if not 0 <= index < spec.total_runs:
        raise IndexError(index)
    point = index // spec.runs
    values = {}
    if spec.grid:
        combos = list(spec.grid.items())
        sizes = [len(v) for _, v in combos]
        for (key, options), j in zip(combos, np.unravel_index(point, sizes), strict=True):
            values[key] = options[int(j)]
    rng = np.random.default_rng(_seed_sequence(spec.seed, index, 1))
    for key, dist in spec.random.items():
        values[key] = draw(dist, rng)
    return values


def load_sweep(path: str | Path) -> tuple[SweepSpec, dict, str]:
    """Read and validate a sweep file.

    Returns
    -------
    (spec, base scenario as a resolved dict, the sweep file's text). Raises ScenarioError with
    the key path for bad input; the base and a set of corner runs are validated up front.
    """
    from ..io.read import ReadError, read_text

    path = Path(path)
    try:
        text = read_text(path, "sweep file")
    except ReadError as exc:
        raise ScenarioError(str(path), str(exc)) from None
    data = _parse_toml(text, str(path))
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise first_error(exc, SweepSpec, data) from None
    base = _base_dict(spec.base, path.parent)
    check_runs(spec, base)
    return spec, base, text


def _base_dict(base: str, folder: Path) -> dict:
    if base in list_presets() and not base.endswith(".toml"):
        return _resolve({"extends": base}, None, set())
    if not base.lower().endswith(".toml"):
        shown = base if len(base) <= 80 else base[:77] + "..."
        raise ScenarioError(
            "base",
            f"must be a preset name ({', '.join(list_presets())}) or a .toml scenario file "
            f"(got {shown!r})",
        )
    path, text = read_named_toml(base, folder, "base")
    target = Path(path)
    return _read_tables(
        _resolve(_parse_toml(text, base, where="base"), target.parent, {path}), target.parent
    )


def scenario_for(spec: SweepSpec, base: dict, index: int) -> Scenario:
    """The validated scenario of run ``index``."""
    ov = {**spec.set, **run_overrides(spec, index), "simulation.seed": run_seed(spec, index)}
    if spec.record_every:
        ov.setdefault("simulation.record_every", spec.record_every)
    return validate(apply_overrides(base, ov))


def _corners(dist):
    if isinstance(dist, Uniform):
        return [dist.low, dist.high]
    if isinstance(dist, Normal):
        return [dist.mean]
    if isinstance(dist, Choice):
        return list(dist.values)
    return [list(dist.values), []]


class _Checker:
    """Validates scenarios that differ from one base by a few overrides, fast.

    Sections no override touches are passed to pydantic as the base's validated models (which it
    does not validate again); the touched ones, and the cross-section checks, are validated in
    full. The result is the same as :func:`validate` on the whole dict.
    """

    def __init__(self, base: dict, model: Scenario):
        self.base = base
        self.sections = {k: getattr(model, k) for k in Scenario.model_fields}

    def __call__(self, overrides: dict) -> None:
        touched = {split_path(k)[0] for k in overrides}
        part = apply_overrides({k: self.base[k] for k in touched if k in self.base}, overrides)
        data = {k: v for k, v in self.sections.items() if k not in touched}
        data.update(part)
        validate(data)


def check_runs(spec: SweepSpec, base: dict) -> None:
    """Validate the base, every grid point and every run's draws, before anything runs.

    A uniform distribution's two ends are validated too, so a range that reaches an invalid value
    is refused even when no draw lands there. Runs whose swept values repeat (grids, choices and
    subsets) are validated once.
    """
    fixed = dict(spec.set)
    try:
        model = validate(apply_overrides(base, fixed))
    except ScenarioError as exc:
        raise ScenarioError(_where(exc.key, fixed, "set"), exc.message) from None
    check = _Checker(apply_overrides(base, fixed), model)
    for combo in itertools.product(*spec.grid.values()):
        ov = dict(zip(spec.grid, combo, strict=True))
        try:
            check(ov)
        except ScenarioError as exc:
            raise ScenarioError(_where(exc.key, ov, "grid"), exc.message) from None
    first = {k: v[0] for k, v in spec.grid.items()}
    for key, dist in spec.random.items():
        for value in _corners(dist):
            try:
                check({**first, key: value})
            except ScenarioError as exc:
                raise ScenarioError(f"random.{key}", f"{exc.key}: {exc.message}") from None
    if spec.random:
        seen: set[str] = set()
        for i in range(spec.total_runs):
            ov = run_overrides(spec, i)
            tag = json.dumps(ov, sort_keys=True, default=str)
            if tag in seen:
                continue
            if len(seen) < 100_000:
                seen.add(tag)
            try:
                check(ov)
            except ScenarioError as exc:
                drawn = {k: ov[k] for k in spec.random}
                where = _where(exc.key, drawn, "random")
                if where == exc.key:
                    where = _where(exc.key, ov, "grid")
                if where == f"random.{exc.key}":
                    message = f"run {i} draws {_got(ov[exc.key], 40)}: {exc.message}"
                else:
                    shown = ", ".join(f"{k} = {_got(v, 40)}" for k, v in drawn.items())
                    message = f"run {i} draws {shown}: {exc.key}: {exc.message}"
                raise ScenarioError(where, message) from None
    if spec.step:
        from ..scenario.loader import check_step
        from ..sim.run import parse_step

        try:
            step = parse_step(spec.step)
        except ValueError as exc:
            raise ScenarioError("step", str(exc)) from None
        check_step(model, step, "step")
    _check_air_fields(spec, base, fixed, model)


def _check_air_fields(spec: SweepSpec, base: dict, fixed: dict, model: Scenario) -> None:
    """Check the air field file(s) the runs read from their metadata, before any run (a FIFO or
    a device there would hang every worker; a malformed field would fail every run)."""
    from ..params import check_air_field

    check_air_field(model)
    for key in ("disturbances.air_field.file", "disturbances.air_field.enabled"):
        for value in spec.grid.get(key, ()):
            try:
                check_air_field(validate(apply_overrides(base, {**fixed, key: value})))
            except ScenarioError as exc:
                raise ScenarioError(f"grid.{key}", f"{exc.key}: {exc.message}") from None


def _where(key: str, overrides: dict, table: str) -> str:
    """Name the sweep key that set a bad scenario value, if one did."""
    for k in overrides:
        if key == k or key.startswith(k + ".") or key.startswith(k + "["):
            return f"{table}.{k}"
    return key


def store_bytes(spec: SweepSpec, base: dict) -> int:
    """An upper estimate of the uncompressed size of the sweep's store [bytes]."""
    from ..sim.batch import record_shape

    first = scenario_for(spec, base, 0)
    n_time = first.simulation.steps // spec.record_every + 1
    m = len(first.thrusters.units)
    per_run = 8 * (8 + 12) + 256  # metrics, vectors and the text columns
    per_run += sum(8 * n_time * math.prod(record_shape(n, m)) for n in spec.record)
    return per_run * spec.total_runs


def check_store_size(spec: SweepSpec, base: dict, out: Path) -> None:
    """Refuse a sweep whose store cannot fit on the disk that would hold it."""
    import shutil

    folder = Path(out).resolve().parent
    while not folder.exists():
        folder = folder.parent
    need = store_bytes(spec, base)
    free = shutil.disk_usage(folder).free
    if need > free:
        raise ScenarioError(
            "runs",
            f"{spec.total_runs} runs would need {need / 1e9:.1f} GB in the store but "
            f"{free / 1e9:.1f} GB are free; record fewer series, raise record_every or run fewer",
        )
