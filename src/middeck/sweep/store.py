"""The sweep's Zarr store: one row per run, written block by block as blocks finish.

Layout (every array's first dimension is ``run``, chunked by the sweep's block size, so a block
is written without touching its neighbours):

* ``done`` (uint8): how many times the block holding the run was written; 0 until written. It is
  the last array written for a block, so a block whose ``done`` is 0 was not (completely)
  written and is redone on ``--resume``. Every chunk write is atomic (a temporary file, then a
  rename; zarr's local store), so an interrupted store is always readable.
* coordinates ``run``, ``axis`` (x, y, z), ``thruster`` (names), ``time`` [s] when series are
  recorded, and one per subset key (``fan`` for ``disturbances.air_jets.fans_on``);
* ``status`` (int8: the codes of ``middeck.sim.batch.STATUS``), ``fault`` (str), ``seed`` (int64),
  ``version`` (str: the middeck version that computed the run), ``params`` (str: the run's
  swept values as JSON);
* every swept parameter as a variable named after its key (``ds["orbit.altitude_km"]``): a
  number as float64 with the schema's unit, a string as a string, a boolean as a boolean, a
  subset key as a boolean (run, member) array (``fans_on`` over ``fan``), anything else as JSON.
* per-run metrics: ``peak_speed_m_s``, ``rms_position_error_m``, ``max_position_error_m``,
  ``settling_time_s``, ``overshoot_m``, ``saturated_fraction``, ``peak_thrust_N``,
  ``air_field_outside_s`` (NaN without a field), ``runaway_energy_J``,
  ``min_cooling_flow_m3_s`` (NaN with the table model), ``wheel_peak_speed_fraction`` and
  ``wheel_full_dump_time`` (NaN without wheels), and (run, axis) ``margin_force``,
  ``margin_torque``, ``peak_disturbance_force``, ``peak_disturbance_torque``, ``dumping_margin``
  (NaN without wheels);
* the recorded time series, (run, time, axis) or (run, time, thruster).

Every numeric variable has ``units`` and every variable a ``long_name``. The group attributes
hold the sweep file, the base scenario, the library versions and the sweep's fingerprint, which
``--resume`` checks. The metadata is consolidated when the store is created (:func:`consolidate`),
so ``xarray.open_zarr(store)`` opens it at once and without a warning; whatever changes the
metadata later must call :func:`consolidate` again.

The fingerprint covers the sweep file and its resolved base scenario. The store is created whole
(a temporary sibling, renamed into place) and carries a middeck manifest; it is written under an
exclusive lock (:class:`middeck.io.outdir.OutputFolder`).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path

import numpy as np

from ..sim.run import STATUS_FLAGS, SUMMARY_ATTRS, SUMMARY_SCALARS

SCALARS = (
    *SUMMARY_SCALARS,
    "runaway_energy_J",
    "min_cooling_flow_m3_s",
    "wheel_peak_speed_fraction",
    "wheel_full_dump_time",
)
VECTORS = (
    "margin_force",
    "margin_torque",
    "peak_disturbance_force",
    "peak_disturbance_torque",
    "dumping_margin",
)

ATTRS = {
    "done": {"units": "1", "long_name": "times the block holding the run was written (0: not yet)"},
    "status": {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in STATUS_FLAGS.items()},
    "fault": {"long_name": "fault message"},
    "version": {"long_name": "middeck version that computed the run"},
    "params": {"long_name": "the run's swept values, as JSON"},
    "seed": {"units": "1", "long_name": "noise seed"},
    **{k: {"units": u, "long_name": n} for k, (u, n) in SUMMARY_ATTRS.items()},
    "runaway_energy_J": {
        "units": "J",
        "long_name": "impact energy with every thruster stuck on (runaway)",
    },
    "min_cooling_flow_m3_s": {
        "units": "m^3/s",
        "long_name": "least fan flow through the electronics at any valve positions (NaN: the "
        "table model)",
    },
    "wheel_peak_speed_fraction": {
        "units": "1",
        "long_name": "peak wheel speed over the run / its limit, the highest over the wheels "
        "(NaN: no wheels)",
    },
    "wheel_full_dump_time": {
        "units": "s",
        "long_name": "time to empty a full wheel with the pure torque left, the longest over the "
        "wheels (inf: never; NaN: no wheels)",
    },
    "dumping_margin": {
        "units": "1",
        "frame": "D",
        "long_name": "(pure-torque authority - peak torque held) / dumping need per axis "
        "(inf: no need; NaN: no wheels)",
    },
    "margin_force": {"units": "1", "long_name": "force authority margin per axis"},
    "margin_torque": {"units": "1", "long_name": "torque authority margin per axis"},
    "peak_disturbance_force": {
        "units": "N",
        "frame": "C",
        "long_name": "peak total disturbance force per axis over the run",
    },
    "peak_disturbance_torque": {
        "units": "N m",
        "frame": "D",
        "long_name": "peak total disturbance torque per axis over the run",
    },
}
"""Attributes of the store's variables (the recorded series take theirs from the run Dataset)."""

COORD_ATTRS = {
    "run": {"long_name": "run index in the sweep"},
    "axis": {"long_name": "vector component along the x, y and z axes of the variable's frame"},
    "thruster": {"long_name": "thruster name"},
    "time": {
        "units": "s",
        "standard_name": "time",
        "long_name": "time since the start of the run",
        "axis": "T",
    },
}


def versions() -> dict:
    import dask
    import numba
    import scipy
    import zarr

    from .._version import __version__

    return {
        "middeck": __version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "dask": dask.__version__,
        "zarr": zarr.__version__,
    }


def numeric_keys(spec) -> list[str]:
    """Swept keys whose values are plain numbers (stored as columns)."""
    from .spec import Choice, Normal, Subset, Uniform

    out = []
    for key in spec.keys:
        if key in spec.grid:
            vals = spec.grid[key]
            ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)
        else:
            d = spec.random[key]
            ok = isinstance(d, (Uniform, Normal)) or (
                isinstance(d, Choice)
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in d.values)
            )
            ok = ok and not isinstance(d, Subset)
        if ok:
            out.append(key)
    return out


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def param_kind(spec, key: str) -> str:
    """How a swept key is stored: ``number``, ``string``, ``bool``, ``subset`` or ``json``."""
    from .spec import Choice, Normal, Subset, Uniform

    if key in spec.grid:
        values = spec.grid[key]
    else:
        d = spec.random[key]
        if isinstance(d, (Uniform, Normal)):
            return "number"
        if isinstance(d, Subset):
            return "subset"
        values = d.values if isinstance(d, Choice) else []
    if values and all(_is_number(v) for v in values):
        return "number"
    if values and all(isinstance(v, str) for v in values):
        return "string"
    if values and all(isinstance(v, bool) for v in values):
        return "bool"
    return "json"


def subset_dim(spec, key: str) -> str:
    """The dimension of a subset key's members: ``fan`` for a ``fans_on`` key."""
    leaf = key.split(".")[-1]
    name = "fan" if leaf == "fans_on" else f"{leaf}_member"
    others = [k for k in spec.keys if k != key and param_kind(spec, k) == "subset"]
    clash = any(
        (k.split(".")[-1] == leaf or (leaf == "fans_on" and k.endswith("fans_on"))) for k in others
    )
    return f"{name}_{spec.keys.index(key)}" if clash else name


def key_attrs(key: str) -> dict:
    """``units`` and ``long_name`` of a scenario key, from the schema's field description."""
    import re
    import typing

    from pydantic import BaseModel

    from ..scenario.schema import Scenario

    model, field = Scenario, None
    for part in key.split("."):
        part = re.sub(r"\[\d+\]$", "", part)
        if model is None or part not in model.model_fields:
            field = None
            break
        field = model.model_fields[part]
        model = None
        stack = [field.annotation]
        while stack:
            a = stack.pop()
            if isinstance(a, type) and issubclass(a, BaseModel):
                model = a
                break
            stack.extend(typing.get_args(a))
    text = (field.description or "") if field is not None else ""
    m = re.match(r"\[([^\]]+)\]\s*(.*)", text)
    units, long = (m.group(1), m.group(2)) if m else ("1", text)
    return {"units": units, "long_name": f"{key}: {long}" if long else key}


def consolidate(path: str | Path) -> None:
    """Write the store's consolidated metadata (zarr warns that v3 has no spec for it yet)."""
    import warnings

    import zarr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(str(path))


def create(
    path: str | Path, spec, base: dict, text: str, n_time: int, n_thrusters: int, scenario_toml: str
):
    """A new, empty store for a sweep at ``path`` (a new folder; nothing there is deleted)."""
    import zarr

    from ..sim.batch import record_shape
    from ..sim.run import record_attrs
    from .spec import scenario_for

    r = spec.total_runs
    b = spec.block_size
    g = zarr.open_group(str(path), mode="a")  # never "w": that would wipe what is there

    def arr(name, dtype, extra=(), fill=None, dims=("run",), attrs=None):
        a = g.create_array(
            name,
            shape=(r, *extra),
            chunks=(b, *extra),
            dtype=dtype,
            dimension_names=list(dims),
            fill_value=fill,
        )
        a.attrs.update(attrs if attrs is not None else ATTRS.get(name, {}))
        return a

    def coord(name, values, dtype):
        a = g.create_array(
            name,
            shape=(len(values),),
            chunks=(max(1, len(values)),),
            dtype=dtype,
            dimension_names=[name],
        )
        a[:] = np.asarray(values, dtype=dtype if dtype is not str else object)
        a.attrs.update(COORD_ATTRS.get(name, {"long_name": name}))

    first = scenario_for(spec, base, 0)
    names = [u.name for u in first.thrusters.units]
    if len(names) != n_thrusters:
        names = [f"thruster {i}" for i in range(n_thrusters)]
    coord("run", np.arange(r), "i8")
    coord("axis", ["x", "y", "z"], str)
    coord("thruster", names, str)
    if spec.record:
        dt = first.simulation.dt_s * spec.record_every
        coord("time", np.arange(n_time) * dt, "f8")
    arr("done", "u1", fill=0)
    arr("status", "i1", fill=-1)
    arr("fault", str, fill="")
    arr("version", str, fill="")
    arr("params", str, fill="")
    arr("seed", "i8", fill=-1)
    for name in SCALARS:
        arr(name, "f8", fill=np.nan)
    for name in VECTORS:
        arr(name, "f8", (3,), fill=np.nan, dims=("run", "axis"))
    for key in spec.keys:
        kind = param_kind(spec, key)
        attrs = key_attrs(key)
        if kind == "number":
            arr(key, "f8", fill=np.nan, attrs=attrs)
        elif kind == "bool":
            arr(key, "bool", fill=False, attrs={"long_name": attrs["long_name"]})
        elif kind == "subset":
            dim = subset_dim(spec, key)
            members = [str(v) for v in spec.random[key].values]
            coord(dim, members, str)
            arr(
                key,
                "bool",
                (len(members),),
                fill=False,
                dims=("run", dim),
                attrs={"long_name": f"{attrs['long_name']} (True: in the run's subset)"},
            )
        else:
            note = "" if kind == "string" else " (JSON)"
            arr(key, str, fill="", attrs={"long_name": attrs["long_name"] + note})
    for name in spec.record:
        shape = record_shape(name, n_thrusters)
        dim = (
            "thruster"
            if shape == (n_thrusters,) and name in ("thrust", "valve_position", "voltage")
            else "axis"
        )
        arr(
            name,
            "f8",
            (n_time, *shape),
            fill=np.nan,
            dims=("run", "time", dim),
            attrs=record_attrs(name, n_thrusters),
        )
    g.attrs.update(
        {
            "kind": "middeck sweep",
            "sweep_toml": text,
            "fingerprint": spec.fingerprint(base),
            "base_scenario_toml": scenario_toml,
            "total_runs": r,
            "block_size": b,
            "record": list(spec.record),
            "record_every": spec.record_every,
            "numeric_keys": numeric_keys(spec),
            "swept_keys": spec.keys,
            "versions": versions(),
            "created_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
    )
    if spec.keys:  # the swept keys are coordinates along run (CF's attribute, read by xarray)
        g["status"].attrs["coordinates"] = " ".join(spec.keys)
    consolidate(path)
    return g


def open_sweep(path: str | Path):
    """A sweep store as an :class:`xarray.Dataset`, its swept keys coordinates in memory.

    ``xarray.open_zarr`` opens the store too (the swept keys are coordinates there as well), but
    lazily, and xarray cannot group by a lazy coordinate: here they are read (one value per run),
    so ``ds.groupby("orbit.altitude_km")`` works; everything else stays lazy.
    """
    import xarray as xr

    ds = xr.open_zarr(str(path), consolidated=None)
    swept = [k for k in ds.attrs.get("swept_keys", []) if k in ds.variables]
    return ds.assign_coords({k: ds[k].load() for k in swept})


def open_existing(path: str | Path, spec=None, base: dict | None = None):
    """Open a store; with ``spec`` (and its resolved ``base``), check it holds that sweep."""
    import zarr

    try:
        g = zarr.open_group(str(path), mode="r+")
        kind = g.attrs.get("kind")
    except (OSError, ValueError, KeyError, TypeError):
        kind = None
    if kind != "middeck sweep":
        raise ValueError(f"{path} is not a middeck sweep store")
    if spec is not None and g.attrs.get("fingerprint") != spec.fingerprint(base):
        raise ValueError(
            f"{path} holds a different sweep (the sweep file or its base scenario changed since "
            "it was made); use a new --out, or --force to start again"
        )
    return g


def done_blocks(g) -> set[int]:
    done = np.asarray(g["done"][:])
    b = int(g.attrs["block_size"])
    n = math.ceil(done.size / b)
    return {k for k in range(n) if np.all(done[k * b : (k + 1) * b] > 0)}


def write_block(g, block: int, payload: dict) -> None:
    """Write a finished block; ``done`` last, so a partial write is redone on resume."""
    b = int(g.attrs["block_size"])
    lo = block * b
    hi = lo + len(payload["seed"])
    for name, values in payload.items():
        if name == "done":
            continue
        g[name][lo:hi] = values
    prev = np.asarray(g["done"][lo:hi])
    g["done"][lo:hi] = prev + 1


def _wheels_max(summary: dict, key: str) -> float:
    """The highest of a per-wheel summary value (None: inf); NaN for a run without wheels."""
    w = summary.get("wheels")
    if not w:
        return math.nan
    return max(math.inf if v is None else float(v) for v in w[key])


def block_payload(results, spec, numeric: list[str], overrides: list[dict], version: str) -> dict:
    """Arrays for one block from its run results (``numeric`` is kept for callers: every swept
    key is stored, as :func:`param_kind` says)."""
    out = {
        "status": np.array([r.status for r in results], dtype=np.int8),
        "fault": np.array([r.fault for r in results], dtype=object),
        "version": np.array([version] * len(results), dtype=object),
        "params": np.array([json.dumps(o) for o in overrides], dtype=object),
        "seed": np.array([r.seed for r in results], dtype=np.int64),
    }
    for name in SCALARS:
        if name == "runaway_energy_J":
            vals = [r.summary["runaway"]["impact_energy_J"] for r in results]
        elif name == "min_cooling_flow_m3_s":
            vals = [(r.summary.get("air_system") or {}).get(name) for r in results]
        elif name == "wheel_peak_speed_fraction":
            vals = [_wheels_max(r.summary, "peak_speed_fraction") for r in results]
        elif name == "wheel_full_dump_time":
            vals = [_wheels_max(r.summary, "full_dump_time_s") for r in results]
        else:
            vals = [r.summary[name] for r in results]
        out[name] = np.array([np.nan if v is None else v for v in vals], dtype=float)
    for part in ("force", "torque"):
        out[f"margin_{part}"] = np.array(
            [[np.inf if v is None else v for v in r.summary["margin"][part]] for r in results]
        )
        key = "force_N" if part == "force" else "torque_Nm"
        out[f"peak_disturbance_{part}"] = np.array(
            [r.summary["peak_disturbance"][key] for r in results]
        )
    out["dumping_margin"] = np.array(
        [
            [np.inf if v is None else v for v in r.summary["wheels"]["dumping_margin"]]
            if r.summary.get("wheels")
            else [np.nan] * 3
            for r in results
        ],
        dtype=float,
    )
    for key in spec.keys:
        kind = param_kind(spec, key)
        vals = [o[key] for o in overrides]
        if kind == "number":
            out[key] = np.array(vals, dtype=float)
        elif kind == "bool":
            out[key] = np.array(vals, dtype=bool)
        elif kind == "subset":
            members = spec.random[key].values
            out[key] = np.array([[m in v for m in members] for v in vals], dtype=bool)
        elif kind == "string":
            out[key] = np.array(vals, dtype=object)
        else:
            out[key] = np.array([json.dumps(v) for v in vals], dtype=object)
    for name in spec.record:
        out[name] = np.stack([r.records[name] for r in results])
    return out
