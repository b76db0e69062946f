"""The closed-loop 6-DOF simulation (``middeck run``): hold, steps and waypoints."""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

from ..core import sources as src
from ..engine.flyer import FAULT_NONE
from ..scenario.schema import Scenario
from . import requirements as rq
from .batch import STATUS, RunSpec, default_record, iter_runs, n_wheels, record_shape
from .loop import initial_loop_state, run_summary  # noqa: F401  (public here as before)
from .requirements import bang_bang_time, runaway, speed_limit  # noqa: F401
from .results import AXIS, coords, provenance, vector
from .survey import SimulationFault


def parse_step(text: str | None) -> dict | None:
    """``"x=0.5"`` -> ``{"x": 0.5}``; None stays None."""
    if text is None:
        return None
    if isinstance(text, dict):
        return text
    out = {}
    for part in str(text).split(","):
        axis, _, value = part.partition("=")
        axis = axis.strip()
        if axis not in AXIS or not value:
            raise ValueError(f"--step: expected AXIS=METRES with AXIS in x, y, z (got {part!r})")
        try:
            v = float(value)
        except ValueError:
            raise ValueError(
                f"--step: expected AXIS=METRES, a distance in metres such as x=0.5 (got {part!r})"
            ) from None
        if not math.isfinite(v) or abs(v) > 10:
            raise ValueError(f"--step: the step must be a finite distance below 10 m (got {v})")
        out[axis] = v
    return out


def _apply_run_overrides(scenario, duration_s, dt_s, seed):
    ov = {}
    if duration_s is not None:
        ov["simulation.duration_s"] = float(duration_s)
    if dt_s is not None:
        ov["simulation.dt_s"] = float(dt_s)
    if seed is not None:
        ov["simulation.seed"] = int(seed)
    return scenario.with_overrides(ov) if ov else scenario


def run_specs(scenario: Scenario, runs, step=None) -> list:
    """The :class:`~middeck.sim.batch.RunSpec` list of a batch.

    ``runs`` is an int N (seeds ``seed, seed + 1, ...``), a list of override dicts (each may set
    ``simulation.seed``; otherwise ``seed + i``), or a list of scenarios.
    """
    base_seed = scenario.simulation.seed
    if isinstance(runs, int):
        if runs < 1:
            raise ValueError(f"runs must be >= 1 (got {runs})")
        return [RunSpec(scenario, base_seed + i, step) for i in range(runs)]
    specs = []
    for i, item in enumerate(runs):
        s = item if isinstance(item, Scenario) else scenario.with_overrides(dict(item))
        seeded = isinstance(item, Scenario) or "simulation.seed" in dict(item)
        specs.append(RunSpec(s, s.simulation.seed if seeded else base_seed + i, step))
    return specs


def simulate(
    scenario: Scenario,
    duration_s: float | None = None,
    dt_s: float | None = None,
    seed: int | None = None,
    step=None,
    on_fault: str | None = None,
    runs=None,
    record=None,
    record_every: int | None = None,
    block_size: int = 64,
    chunk_steps: int = 20000,
    progress=None,
) -> xr.Dataset:
    """Run the closed loop of a scenario, once or as a batch, and return a Dataset.

    Parameters
    ----------
    scenario : a validated scenario.
    duration_s, dt_s, seed : override ``scenario.simulation``.
    step : ``{"x": 0.5}`` or ``"x=0.5"``, a step of the position reference at t = 0 [m].
    on_fault : for a single run ``"raise"`` (default) or ``"truncate"`` (return the run up to its
        failure, with the message in the ``fault`` attribute); a batch always records the
        failure in ``status`` and ``fault`` and finishes the other runs.
    runs : None for one run, or a batch: an int N, a list of override dicts or of scenarios
        (see :func:`run_specs`).
    record : time series to keep (names in :data:`middeck.sim.batch.RECORDABLE`); default all
        for a single run (the wheels' only with wheels), ``["position"]`` for a batch.
    record_every : keep every k-th step (default ``scenario.simulation.record_every``).
    block_size, chunk_steps : memory bounds (see :mod:`middeck.sim.batch`).
    progress : callable receiving the number of runs finished, for progress bars.

    Returns
    -------
    A single run: dims ``time``, ``axis``, ``thruster`` (and ``wheel`` with wheels), the
    recorded series, the summary variables of :func:`summary_variables` (``margin_force``,
    ``authority_force``, ``requirement_met``, ``status``, ...) and the JSON summary in the
    ``summary_json`` attribute.
    A batch: the same variables with a leading ``run`` dim.

    Raises
    ------
    SimulationFault for a single run that goes non-finite or leaves the cabin box.
    """
    scenario = _apply_run_overrides(scenario, duration_s, dt_s, seed)
    step = parse_step(step)
    every = record_every or scenario.simulation.record_every
    single = runs is None
    specs = run_specs(scenario, 1 if single else runs, step)
    if record is None:
        record = default_record(scenario) if single else ("position",)
    _check_memory(specs, record, every)
    results = list(iter_runs(specs, record, every, block_size, chunk_steps, progress))
    if single:
        res = results[0]
        if res.status != FAULT_NONE and (on_fault or "raise") != "truncate":
            st = res.summary
            raise SimulationFault(
                res.fault, st["fault_time_s"], np.asarray(st["fault_state"]), res.status
            )
        return run_dataset(specs[0].scenario, res, every, step)
    return batch_dataset(specs, results, every, step)


MAX_BATCH_BYTES = 4e9
"""Largest record set ``simulate`` keeps in memory; beyond it, stream (iter_runs or a sweep)."""


def _check_memory(specs, record, every) -> None:
    s = specs[0].scenario
    n_rec = s.simulation.steps // every + 1
    m = len(s.thrusters.units)
    w = n_wheels(s)
    need = len(specs) * n_rec * sum(8 * int(np.prod(record_shape(n, m, w))) for n in record)
    if need > MAX_BATCH_BYTES:
        raise ValueError(
            f"runs: {len(specs)} runs recording {list(record)} every {every} steps would hold "
            f"{need / 1e9:.1f} GB in memory; record fewer series, raise record_every, or stream "
            "with middeck.sim.batch.iter_runs or middeck sweep"
        )


def _names(scenario):
    return [u.name for u in scenario.thrusters.units]


def _wheel_names(scenario):
    """The wheel coordinate's names (None without wheels: no ``wheel`` dimension)."""
    return [u.name for u in scenario.wheels.units] if scenario.wheels.enabled else None


def record_attrs(name: str, m: int = 1) -> dict:
    """The attributes (units, frame, long_name) of a recorded series, as every Dataset has them."""
    dummy = np.zeros((1, *record_shape(name, m, 1)))
    return dict(_variables({name: dummy}, [f"t{i}" for i in range(m)])[name].attrs)


WHEEL_SERIES = {
    "wheel_speed": ("rad/s", "wheel speed relative to the free-flyer"),
    "wheel_torque": ("N m", "wheel motor torque (after its limits), held over the period"),
}
WHEEL_VECTORS = {
    "wheel_momentum": ("N m s", "reaction wheels' momentum relative to the free-flyer"),
    "dumping_torque": ("N m", "momentum-management torque on the wheels (and by the thrusters)"),
}


def _variables(records: dict, names, lead=()) -> dict:
    th = (*lead, "time", "thruster")
    units = {
        "position": ("m", "C", "free-flyer CM relative to home"),
        "velocity": ("m/s", "C", "free-flyer velocity relative to the cabin"),
        "attitude": ("rad", "C", "rotation vector of D relative to C"),
        "angular_velocity": ("rad/s", "D", "rate of D relative to C"),
        "reference": ("m", "C", "position reference (shaped)"),
        "force_command": ("N", "C", "position channels' force command"),
        "torque_command": ("N m", "D", "attitude channels' torque command"),
    }
    data = {}
    for name, arr in records.items():
        if name == "thrust":
            data[name] = xr.Variable(
                th, arr, {"units": "N", "long_name": "net thrust along each thruster axis"}
            )
        elif name == "valve_position":
            data[name] = xr.Variable(th, arr, {"units": "m", "long_name": "valve position"})
        elif name == "voltage":
            data[name] = xr.Variable(th, arr, {"units": "V", "long_name": "motor voltage"})
        elif name in WHEEL_SERIES:
            u, long = WHEEL_SERIES[name]
            data[name] = xr.Variable((*lead, "time", "wheel"), arr, {"units": u, "long_name": long})
        elif name in WHEEL_VECTORS:
            u, long = WHEEL_VECTORS[name]
            data[name] = vector(arr, u, "D", long, dims=(*lead, "time", "axis"))
        elif name in units:
            u, frame, long = units[name]
            data[name] = vector(arr, u, frame, long, dims=(*lead, "time", "axis"))
        else:
            quantity, source = src.split_variable(name)
            data[name] = vector(
                arr,
                "N" if quantity == "force" else "N m",
                "C" if quantity == "force" else "D",
                f"{src.label(source)}: {quantity}",
                dims=(*lead, "time", "axis"),
            )
    return data


def run_dataset(scenario, res, every, step) -> xr.Dataset:
    """The ``run.nc`` Dataset of one run."""
    records = dict(res.records)
    n_rec = next(iter(records.values())).shape[0] if records else 0
    if res.status != FAULT_NONE:
        end = min(n_rec, (res.summary["fault_step"] - 1) // every + 1)
        records = {k: v[:end] for k, v in records.items()}
        n_rec = end
    t = np.arange(n_rec) * scenario.simulation.dt_s * every
    data = _variables(records, _names(scenario))
    data.update(summary_variables([scenario], [res], step, lead=()))
    crd = coords(t, _names(scenario), wheels=_wheel_names(scenario))
    ds = xr.Dataset(data, coords=crd).set_coords(REQUIREMENT_COORDS)
    ds.attrs.update(
        provenance(
            scenario,
            kind="run",
            dt_s=scenario.simulation.dt_s,
            duration_s=scenario.simulation.duration_s,
            seed=res.seed,
            step=_step_text(step),
        )
    )
    if res.fault:
        ds.attrs["fault"] = res.fault
    ds.attrs["summary_json"] = json.dumps(res.summary)
    return ds


def _step_text(step) -> str:
    return "" if not step else ",".join(f"{k}={v}" for k, v in step.items())


SUMMARY_SCALARS = (
    "peak_speed_m_s",
    "rms_position_error_m",
    "max_position_error_m",
    "settling_time_s",
    "overshoot_m",
    "saturated_fraction",
    "peak_thrust_N",
    "air_field_outside_s",
)


SUMMARY_ATTRS = {
    "peak_speed_m_s": ("m/s", "peak speed of the free-flyer relative to the cabin"),
    "rms_position_error_m": ("m", "RMS position error over the run"),
    "max_position_error_m": ("m", "largest position error over the run"),
    "settling_time_s": ("s", "settling time of the step (NaN: no step, or not settled)"),
    "overshoot_m": ("m", "overshoot of the step (NaN: no step)"),
    "saturated_fraction": ("1", "fraction of controller updates with a saturated thruster"),
    "peak_thrust_N": ("N", "largest thrust of any thruster"),
    "air_field_outside_s": ("s", "time the free-flyer spent outside the air field (NaN: none)"),
}
"""Units and long names of the per-run scalars (:data:`SUMMARY_SCALARS`)."""

STATUS_FLAGS = {
    "flag_values": np.array(sorted(STATUS), dtype=np.int8),
    "flag_meanings": " ".join(
        STATUS[k].replace(" ", "_").replace("-", "_") for k in sorted(STATUS)
    ),
    "long_name": "how the run ended",
}


REQUIREMENT_COORDS = ("requirement", "requirement_name", "requirement_gating", "requirement_unit")


def summary_variables(scenarios, results, step=None, lead=("run",)) -> dict:
    """The per-run summary variables shared by a single run (``lead=()``) and a batch.

    Scalars (:data:`SUMMARY_SCALARS`, ``runaway_energy_J``, ``speed_limit_m_s``, ``status``,
    ``fault``, ``seed``, ``requirements_passed``), per axis ``authority_force``,
    ``authority_torque``, ``peak_disturbance_force`` (C), ``peak_disturbance_torque`` (D),
    ``margin_force``, ``margin_torque`` (``inf``: no disturbance on that axis), and per
    requirement of :func:`middeck.sim.requirements.run_checks` (coordinate ``requirement``, with
    ``requirement_name`` and ``requirement_gating``) ``requirement_value``, ``requirement_limit``
    and ``requirement_met``.
    """
    single = not lead

    def var(dims, values, attrs, dtype=float):
        arr = np.asarray(values, dtype=dtype)
        return xr.Variable((*lead, *dims), arr[0] if single else arr, attrs)

    sums = [r.summary for r in results]
    data = {}
    for key in SUMMARY_SCALARS:
        units, long = SUMMARY_ATTRS[key]
        vals = [np.nan if s[key] is None else s[key] for s in sums]
        data[key] = var((), vals, {"units": units, "long_name": long})
    for key, long in (
        ("authority", "largest pure {q} along each axis (thruster authority)"),
        ("peak_disturbance", "peak total disturbance {q} per axis over the run"),
    ):
        for part, q, units in (("force_N", "force", "N"), ("torque_Nm", "torque", "N m")):
            attrs = {"units": units, "long_name": long.format(q=q)}
            if key == "peak_disturbance":
                attrs["frame"] = "C" if q == "force" else "D"
            data[f"{key}_{q}"] = var(("axis",), [s[key][part] for s in sums], attrs)
    for q in ("force", "torque"):
        m = [[np.inf if v is None else v for v in s["margin"][q]] for s in sums]
        data[f"margin_{q}"] = var(
            ("axis",),
            m,
            {
                "units": "1",
                "long_name": f"authority margin: {q} authority / peak disturbance {q} per axis "
                "(inf: no disturbance)",
            },
        )
    data["runaway_energy_J"] = var(
        (),
        [s["runaway"]["impact_energy_J"] for s in sums],
        {"units": "J", "long_name": "impact energy with every thruster stuck on (runaway)"},
    )
    if any("air_system" in s for s in sums):
        data["min_cooling_flow_m3_s"] = var(
            (),
            [
                s["air_system"]["min_cooling_flow_m3_s"] if "air_system" in s else np.nan
                for s in sums
            ],
            {
                "units": "m^3/s",
                "long_name": "least fan flow through the electronics at any valve positions",
            },
        )
    data["speed_limit_m_s"] = var(
        (), [s["speed_limit_m_s"] for s in sums], {"units": "m/s", "long_name": "speed limit"}
    )
    data["status"] = var((), [r.status for r in results], dict(STATUS_FLAGS), dtype=np.int8)
    data["fault"] = var((), [r.fault for r in results], {"long_name": "fault message"}, dtype=str)
    data["seed"] = var((), [r.seed for r in results], {"long_name": "noise seed"}, dtype=np.int64)
    if scenarios[0].wheels.enabled:
        data.update(_wheel_variables(sums, var))
    checks = [
        rq.run_checks(sc, s, s if step else None) for sc, s in zip(scenarios, sums, strict=True)
    ]
    keys = [c.key for c in checks[0]]
    for cs in checks:
        if [c.key for c in cs] != keys:
            raise ValueError("every run of a batch must check the same requirements")
    data["requirement"] = xr.Variable(
        ("requirement",), keys, {"long_name": "requirement key (middeck.sim.requirements)"}
    )
    data["requirement_name"] = xr.Variable(
        ("requirement",), [c.name for c in checks[0]], {"long_name": "requirement"}
    )
    data["requirement_gating"] = xr.Variable(
        ("requirement",),
        np.array([c.gating for c in checks[0]]),
        {"long_name": "decides the verdict (false: a design target)"},
    )
    data["requirement_unit"] = xr.Variable(
        ("requirement",),
        [c.unit or "1" for c in checks[0]],
        {"long_name": "unit of each requirement's value and limit (UDUNITS)"},
    )
    # Mixed units along one dimension: CF has no per-element `units`, so the two carry none and
    # the unit of each element is the coordinate requirement_unit
    data["requirement_value"] = var(
        ("requirement",),
        [[np.nan if c.value is None else c.value for c in cs] for cs in checks],
        {"long_name": "measured value of each requirement, in requirement_unit"},
    )
    data["requirement_limit"] = var(
        ("requirement",),
        [[c.limit for c in cs] for cs in checks],
        {"long_name": "limit of each requirement, in requirement_unit"},
    )
    data["requirement_met"] = var(
        ("requirement",),
        [[c.ok for c in cs] for cs in checks],
        {"long_name": "the requirement is met"},
        dtype=bool,
    )
    data["requirements_passed"] = var(
        (),
        [rq.verdict(cs).ok for cs in checks],
        {"long_name": "every gating requirement is met (the verdict)"},
        dtype=bool,
    )
    return data


WHEEL_SUMMARY = {
    "wheel_peak_speed_fraction": (
        "wheel",
        "peak_speed_fraction",
        "1",
        "peak wheel speed over the run / its limit (<= 1: within the limit)",
    ),
    "wheel_peak_speed": ("wheel", "peak_speed_rad_s", "rad/s", "peak |wheel speed| over the run"),
    "wheel_full_dump_time": (
        "wheel",
        "full_dump_time_s",
        "s",
        "time to empty a full wheel with the pure torque left along its axis (inf: never)",
    ),
    "wheel_peak_momentum": (
        "axis",
        "peak_momentum_Nms",
        "N m s",
        "peak |wheels' momentum| per D axis over the run",
    ),
    "dumping_margin": (
        "axis",
        "dumping_margin",
        "1",
        "(pure-torque authority - peak torque held) / dumping need, per D axis (inf: no need)",
    ),
    "dumping_fraction": ((), "dump_fraction", "1", "share of control periods spent dumping"),
    "dumping_events": ((), "dump_events", "1", "times momentum dumping started"),
}
"""The wheels' per-run summary variables: (dim, summary key, units, long name)."""


def _wheel_variables(sums, var) -> dict:
    """The wheels' summary variables (:data:`WHEEL_SUMMARY`) of a single run or a batch."""
    out = {}
    for name, (dim, key, units, long) in WHEEL_SUMMARY.items():
        dims = () if dim == () else (dim,)
        vals = [s["wheels"][key] for s in sums]
        if dims:
            vals = [[np.inf if v is None else v for v in row] for row in vals]
        attrs = {"units": units, "long_name": long}
        if dim == "axis":
            attrs["frame"] = "D"
        out[name] = var(dims, vals, attrs)
    return out


def batch_dataset(specs, results, every, step) -> xr.Dataset:
    """A batch's Dataset: records with a leading run dim and per-run summaries."""
    base = specs[0].scenario
    names = _names(base)
    recs = {}
    for name in results[0].records:
        recs[name] = np.stack([r.records[name] for r in results])
    n_rec = base.simulation.steps // every + 1
    t = np.arange(n_rec) * base.simulation.dt_s * every
    data = _variables(recs, names, lead=("run",))
    data.update(summary_variables([sp.scenario for sp in specs], results, step, lead=("run",)))
    ds = xr.Dataset(data, coords=coords(t, names, runs=len(results), wheels=_wheel_names(base)))
    ds = ds.set_coords(REQUIREMENT_COORDS)
    ds.attrs.update(
        provenance(
            base,
            kind="batch",
            dt_s=base.simulation.dt_s,
            duration_s=base.simulation.duration_s,
            step=_step_text(step),
        )
    )
    return ds


def summary_of(ds) -> dict:
    """The summary dict stored in a run Dataset."""
    return json.loads(ds.attrs["summary_json"])


def without_pid(scenario: Scenario) -> Scenario | None:
    """The thesis's loop without PID: T(s) alone on the position error (thesis Figure 5.16).

    None when the thesis drive does not apply (single nozzles have no voltage-to-force line).
    """
    if any(u.kind != "t_nozzle" for u in scenario.thrusters.units):
        return None
    unit = {"kp": [1.0, 1.0, 1.0], "ki": [0.0, 0.0, 0.0], "kd": [0.0, 0.0, 0.0]}
    return scenario.with_overrides(
        {
            "control.drive": "thesis_voltage",
            "control.reference": "step",
            "control.tuning.method": "manual",
            "control.position": unit,
            "control.attitude": unit,
        }
    )
