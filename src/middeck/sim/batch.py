"""Batches of closed-loop runs: shared host propagation, time chunks, bounded memory.

Runs are independent: each has its own scenario values and its own noise generator, so run i of
a batch is bit-identical to run i simulated alone, whatever the batch, its block size or its time
chunking. The host is propagated once per distinct host configuration and time chunk, and shared
by every run of the block that flies it (the thesis's "precalculated" disturbances).

Memory is bounded by the block size: runs are processed in blocks of ``block_size``; each block
is integrated chunk by chunk (``chunk_steps`` steps at a time) and its results are yielded when
it finishes. Only the variables named in ``record`` are kept, every ``record_every`` steps.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core import sources as src
from ..core.rotations import rotvec_from_quat
from ..engine import closed_loop as cl
from ..engine.flyer import FAULT_NONE, STATUS  # noqa: F401  (STATUS: re-exported)
from ..scenario.schema import Scenario
from .loop import initial_loop_state, run_summary
from .setup_cache import SetupCache as _Cache
from .setup_cache import clear_caches  # noqa: F401  (re-exported)
from .setup_cache import host_series as _host_series
from .survey import fault_message

RECORDABLE = (
    "position",
    "velocity",
    "attitude",
    "angular_velocity",
    "reference",
    "thrust",
    "valve_position",
    "voltage",
    "force_command",
    "torque_command",
    *src.output_variables(),
    "wheel_speed",
    "wheel_torque",
    "wheel_momentum",
    "dumping_torque",
)
"""Time series a run can record."""

WHEEL_RECORDS = ("wheel_speed", "wheel_torque", "wheel_momentum", "dumping_torque")
"""The reaction wheels' series (recordable when the scenario's wheels are enabled)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch: a scenario, its noise seed and an optional reference step."""

    scenario: Scenario
    seed: int
    step: dict | None = None


@dataclass
class RunResult:
    """What one run produced. ``records`` maps variable names to (T, ...) arrays."""

    index: int
    seed: int
    status: int
    fault: str
    summary: dict
    records: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == FAULT_NONE


def check_recordable(names: Sequence[str], wheels: bool = True) -> list[str]:
    """The names, checked against :data:`RECORDABLE` (ValueError naming the bad ones); the
    wheels' series need ``wheels`` (a scenario with wheels enabled)."""
    bad = [n for n in names if n not in RECORDABLE]
    if bad:
        raise ValueError(f"cannot record {bad}; allowed: {list(RECORDABLE)}")
    if not wheels and any(n in WHEEL_RECORDS for n in names):
        raise ValueError(
            f"cannot record {[n for n in names if n in WHEEL_RECORDS]}: the scenario has no "
            "reaction wheels (wheels.enabled = false)"
        )
    return list(names)


def default_record(scenario: Scenario) -> tuple[str, ...]:
    """Every series a single run of ``scenario`` records by default: all of
    :data:`RECORDABLE`, the wheels' only when it has wheels."""
    if scenario.wheels.enabled:
        return RECORDABLE
    return tuple(n for n in RECORDABLE if n not in WHEEL_RECORDS)


def n_wheels(scenario: Scenario) -> int:
    """Wheels a run of the scenario flies (0 when they are not enabled)."""
    return len(scenario.wheels.units) if scenario.wheels.enabled else 0


def _common_clock(specs: Sequence[RunSpec]) -> tuple[float, int, int]:
    sims = {(r.scenario.simulation.dt_s, r.scenario.simulation.steps) for r in specs}
    if len(sims) != 1:
        raise ValueError("every run of a batch needs the same dt_s and duration_s")
    dt, steps = sims.pop()
    return dt, steps


def iter_runs(
    specs: Sequence[RunSpec],
    record: Sequence[str] = (),
    record_every: int = 1,
    block_size: int = 64,
    chunk_steps: int = 20000,
    progress: Callable[[int], None] | None = None,
) -> Iterator[RunResult]:
    """Integrate a batch of runs, yielding each run's result (in order) as its block finishes.

    Parameters
    ----------
    specs : the runs.
    record : names from :data:`RECORDABLE` to keep as time series.
    record_every : keep every k-th step of them.
    block_size : runs integrated together; bounds the memory of the records.
    chunk_steps : steps integrated per chunk; bounds the memory of the host series.
    progress : called with the number of runs finished after each block.
    """
    if not specs:
        check_recordable(record)
        return
    record = check_recordable(record, any(n_wheels(r.scenario) for r in specs))
    dt, steps = _common_clock(specs)
    cache = _Cache()
    for start in range(0, len(specs), block_size):
        block = specs[start : start + block_size]
        yield from _run_block(block, start, dt, steps, record, record_every, chunk_steps, cache)
        if progress is not None:
            progress(len(block))


def _run_block(block, start, dt, steps, record, every, chunk_steps, cache):
    runs = []
    hosts = {}
    for spec in block:
        s = spec.scenario
        cfg, key = cache.host_config(s)
        hosts.setdefault(key, {"config": cfg, "key": key, "state": None, "runs": []})
        act, ctl, names = cache.loop_params(s, spec.step)
        rng = np.random.default_rng(spec.seed)
        st = initial_loop_state(act, ctl, rng)
        runs.append(
            {
                "spec": spec,
                "params": cache.flyer_params(s),
                "act": act,
                "ctl": ctl,
                "names": names,
                "rng": rng,
                "st": st,
                "out": {},
                "host": key,
            }
        )
        hosts[key]["runs"].append(len(runs) - 1)
    n_rec = steps // every + 1
    want_records = bool(record)
    m = max(len(r["names"]) for r in runs)
    w = max(n_wheels(r["spec"].scenario) for r in runs)
    dummy = cl.allocate_loop_records(1, m, w)
    k0 = 0
    while True:
        n = min(chunk_steps, steps - k0)
        final = k0 + n >= steps
        first = -(-k0 // every)
        last = (k0 + n) // every if final else (k0 + n - 1) // every
        rows = max(0, last - first + 1)
        rec = cl.allocate_loop_records(max(rows, 1), m, w) if want_records else None
        for host in hosts.values():
            hs, host["state"] = _host_series(
                host["config"], host["key"], n, dt, k0, host["state"], k0 == 0 and final
            )
            for i in host["runs"]:
                r = runs[i]
                st = r["st"]
                if st.fault[0] != FAULT_NONE:
                    continue
                if want_records and r["out"] == {}:
                    r["out"] = {name: None for name in record}
                recs = rec if want_records else dummy
                cl.closed_loop_kernel(
                    st,
                    k0,
                    n,
                    dt,
                    hs,
                    r["params"],
                    r["act"],
                    r["ctl"],
                    r["rng"],
                    every,
                    recs,
                    want_records,
                    final,
                )
                if want_records:
                    _collect(r, recs, rows, first, n_rec, record)
        if final:
            break
        k0 += n
    for i, r in enumerate(runs):
        yield _result(start + i, r, dt, every, cache)


def _collect(r, rec, rows, first, n_rec, record):
    """Copy this chunk's requested rows into the run's output arrays."""
    m = len(r["names"])
    w = n_wheels(r["spec"].scenario)
    fields = {
        "position": rec.position,
        "velocity": rec.velocity,
        "angular_velocity": rec.omega_DC_D,
        "reference": rec.reference,
        "thrust": rec.thrust[:, :m],
        "valve_position": rec.valve[:, :m],
        "voltage": rec.voltage[:, :m],
        "force_command": rec.force_command,
        "torque_command": rec.torque_command,
        "wheel_speed": rec.wheel_speed[:, :w],
        "wheel_torque": rec.wheel_torque[:, :w],
        "wheel_momentum": rec.wheel_momentum,
        "dumping_torque": rec.dumping_torque,
    }
    for name in record:
        if r["out"][name] is None:
            shape = record_shape(name, m, w)
            # NaN where a later chunk or a failure leaves rows unwritten; one chunk writes all
            whole = first == 0 and rows == n_rec
            r["out"][name] = (
                np.empty((n_rec,) + shape) if whole else np.full((n_rec,) + shape, np.nan)
            )
        out = r["out"][name]
        if name == "attitude":
            q = rec.quat_DC[:rows]
            good = np.all(np.isfinite(q), axis=-1)
            block = np.full((rows, 3), np.nan)
            if good.any():
                block[good] = rotvec_from_quat(q[good])
        elif name in fields:
            block = fields[name][:rows]
        else:
            quantity, source = src.split_variable(name)
            arr = rec.src_force if quantity == "force" else rec.src_torque
            if source == "total":
                # the sources added in registry order: numpy's own order for sum(axis=1), and
                # bit-identical to it, without its slow strided reduction
                block = arr[:rows, 0].copy()
                for k in range(1, arr.shape[1]):
                    block += arr[:rows, k]
            else:
                block = arr[:rows, src.INDEX[source]]
        out[first : first + rows] = block


def record_shape(name: str, m: int, w: int = 0) -> tuple[int, ...]:
    """The shape of one sample of a series: per thruster (m), per wheel (w) or a vector."""
    if name in ("thrust", "valve_position", "voltage"):
        return (m,)
    return (w,) if name in ("wheel_speed", "wheel_torque") else (3,)


def _result(index, r, dt, every, cache) -> RunResult:
    st = r["st"]
    spec = r["spec"]
    fault = ""
    status = int(st.fault[0])
    if status != FAULT_NONE:
        fault = fault_message(status, int(st.fault[1]), dt, st.flyer, run=index)
        # samples after the failure are not data
        end = (int(st.fault[1]) - 1) // every + 1
        for arr in r["out"].values():
            if arr is not None:
                arr[end:] = np.nan
    summary = run_summary(
        spec.scenario, st, spec.step, r["ctl"], dt, static=cache.static_summary(spec.scenario)
    )
    summary["status"] = STATUS[status]
    summary["fault"] = fault or None
    return RunResult(
        index=index,
        seed=spec.seed,
        status=status,
        fault=fault,
        summary=summary,
        records={k: v for k, v in r["out"].items() if v is not None},
    )
