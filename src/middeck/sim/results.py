"""Shared pieces of result Datasets: coordinates, units and provenance (CF-1.10).

Every Dataset follows the CF conventions where they apply: ``Conventions = "CF-1.10"``, units in
UDUNITS spelling on every variable, a ``long_name`` on every variable and coordinate, and a
``standard_name`` only where the CF standard-name table has one (``time``, ``air_density``);
vectors also carry the ``frame`` their components are in (not a CF attribute).
"""

from __future__ import annotations

import datetime as _dt

import numpy as np
import xarray as xr

from .._version import __version__

AXIS = ("x", "y", "z")
CONVENTIONS = "CF-1.10"

TIME_ATTRS = {
    "units": "s",
    "standard_name": "time",
    "long_name": "time since the start of the run",
    "axis": "T",
}
AXIS_ATTRS = {"long_name": "vector component along the x, y and z axes of the variable's frame"}
THRUSTER_ATTRS = {"long_name": "thruster name"}
RUN_ATTRS = {"long_name": "run index in the batch"}
WHEEL_ATTRS = {"long_name": "reaction wheel name"}


def coords(t, thrusters=None, runs: int | None = None, wheels=None) -> dict:
    """The coordinates of a result: ``time`` [s], ``axis``, optionally ``thruster``, ``run`` and
    ``wheel``, each with its attributes."""
    out = {
        "time": xr.Variable(("time",), np.asarray(t, dtype=float), dict(TIME_ATTRS)),
        "axis": xr.Variable(("axis",), list(AXIS), dict(AXIS_ATTRS)),
    }
    if thrusters is not None:
        out["thruster"] = xr.Variable(("thruster",), list(thrusters), dict(THRUSTER_ATTRS))
    if runs is not None:
        out["run"] = xr.Variable(("run",), np.arange(runs), dict(RUN_ATTRS))
    if wheels is not None:
        out["wheel"] = xr.Variable(("wheel",), list(wheels), dict(WHEEL_ATTRS))
    return out


_TOML: dict[str, str] = {}


def scenario_toml(scenario) -> str:
    """``scenario.to_toml()``, kept for the last few scenarios (the TOML writer is slow, and a
    session tends to repeat its scenario)."""
    key = scenario.model_dump_json()
    text = _TOML.get(key)
    if text is None:
        if len(_TOML) >= 16:
            _TOML.pop(next(iter(_TOML)))
        text = _TOML[key] = scenario.to_toml()
    return text


def clear_toml_cache() -> None:
    """Forget the TOML texts kept by :func:`scenario_toml`."""
    _TOML.clear()


def provenance(scenario, **extra) -> dict:
    """Dataset attributes that record where a result came from."""
    attrs = {
        "middeck_version": __version__,
        "scenario_name": scenario.name,
        "scenario_toml": scenario_toml(scenario),
        "created_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "Conventions": CONVENTIONS,
        "title": f"middeck {extra.get('kind', 'result')} of {scenario.name}",
        "source": f"middeck {__version__}",
        "comment": "SI units; vectors in the frame named in each variable's 'frame' attribute",
    }
    attrs.update({k: v for k, v in extra.items() if v is not None})
    return attrs


def vector(data, units: str, frame: str, long_name: str, dims=("time", "axis")) -> xr.Variable:
    return xr.Variable(
        dims, np.asarray(data), {"units": units, "frame": frame, "long_name": long_name}
    )


def scalar(data, units: str, long_name: str, dims=("time",)) -> xr.Variable:
    return xr.Variable(dims, np.asarray(data), {"units": units, "long_name": long_name})
