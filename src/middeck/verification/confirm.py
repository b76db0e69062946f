"""Closed-loop confirmation of the search's candidates.

Every distinct candidate point (and the scenario's own, nominal point) is validated as a scenario
and flown in closed loop: a hold over the run with ``seeds`` noise seeds (the noisy requirements
take the worst seed), and for the step's design target a step manoeuvre with the same seeds. The
runs go through :func:`middeck.sim.batch.iter_runs`, in this process or in blocks on Dask (a
local cluster or a running scheduler), as sweeps do.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..scenario.loader import ScenarioError
from ..scenario.schema import Scenario
from .screen import directional_margin

RECORD = ("position", "force_total", "torque_total")
RECORD_EVERY = 10
DIRECTION_SAMPLES = 60
"""Instants of a run at which the directional margin is evaluated (and each axis's peak)."""


@dataclass
class Point:
    """One envelope point to confirm: its overrides and what it was picked for."""

    overrides: dict
    reasons: list = field(default_factory=list)
    scenario: Scenario | None = None
    error: str = ""
    runs: list = field(default_factory=list)  # (kind, seed, summary, status, fault, records)

    @property
    def ident(self) -> str:
        return json.dumps(self.overrides, sort_keys=True, default=str)


def _run_block(items: list) -> list:
    """Worker task: fly each (scenario dict, seed, step) and return what confirmation needs."""
    from ..io import faults
    from ..scenario.loader import validate
    from ..sim.batch import RunSpec, iter_runs

    faults.point("task")  # crash tests: a worker that dies while it flies the block
    specs = [RunSpec(validate(d), seed, step) for d, seed, step in items]
    out = []
    for res in iter_runs(specs, RECORD, RECORD_EVERY, block_size=len(specs)):
        out.append((res.summary, res.status, res.fault, res.records))
    return out


def _client(workers: int | None, scheduler: str | None):
    from ..sweep.runner import _client as sweep_client

    return sweep_client(workers, scheduler)


def _clock(item) -> tuple:
    sim = item[0].get("simulation", {})
    return (sim.get("dt_s"), sim.get("duration_s"))


def fly(
    base: Scenario,
    points: list[Point],
    seeds: int,
    step: dict | None,
    step_points: set[str],
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
    block: int = 8,
) -> None:
    """Run every point's holds (and steps where asked), filling ``Point.runs`` in place."""
    base = base.model_copy(update={"envelope": None})
    items, owners = [], []
    for p in points:
        try:
            p.scenario = base.with_overrides(p.overrides)
        except ScenarioError as exc:
            p.error = str(exc)
            continue
        d = p.scenario.to_dict()
        seed0 = p.scenario.simulation.seed
        for i in range(seeds):
            items.append((d, seed0 + i, None))
            owners.append((p, "hold", seed0 + i))
            if step and p.ident in step_points:
                items.append((d, seed0 + i, step))
                owners.append((p, "step", seed0 + i))
    # the runs of a block share one clock (dt and duration): group by clock, then cut blocks
    by_clock: dict[tuple, list[int]] = {}
    for n, (d, _, _) in enumerate(items):
        sim = d.get("simulation", {})
        by_clock.setdefault((sim.get("dt_s"), sim.get("duration_s")), []).append(n)
    order = [n for group in by_clock.values() for n in group]
    items = [items[n] for n in order]
    owners = [owners[n] for n in order]
    chunks = [items[k : k + block] for k in range(0, len(items), block)]
    chunks = [
        [it for it in c if _clock(it) == clock]
        for c in chunks
        for clock in dict.fromkeys(_clock(it) for it in c)
    ]
    results: list = []
    local = workers == 1 and scheduler is None
    if local:
        for c in chunks:
            results.extend(_run_block(c))
            if progress:
                progress(len(c))
    else:
        from dask.distributed import KilledWorker

        cluster, client = _client(workers, scheduler)
        try:
            futs = [client.submit(_run_block, c, pure=False) for c in chunks]
            for n, (f, c) in enumerate(zip(futs, chunks, strict=True)):
                try:
                    results.extend(f.result())
                except KilledWorker:
                    raise _worker_died(owners[n * block : n * block + len(c)]) from None
                if progress:
                    progress(len(c))
        finally:
            client.close()
            try:
                cluster.close()
            except Exception:  # noqa: BLE001 - a remote scheduler has no cluster to close
                pass
    for (p, kind, seed), (summary, status, fault, records) in zip(owners, results, strict=True):
        p.runs.append((kind, seed, summary, status, fault, records))


def _worker_died(owners: list):
    """The exit-3 fault for a chunk of runs whose workers died: it names the first run."""
    import dask

    from ..sim.survey import WorkerDied, worker_died_message

    p, kind, seed = owners[0]
    more = f" and {len(owners) - 1} more runs" if len(owners) > 1 else ""
    attempts = int(dask.config.get("distributed.scheduler.allowed-failures", 3)) + 1
    what = f"verify: the {kind} of envelope point {p.ident} with seed {seed}{more}"
    return WorkerDied(worker_died_message(what, attempts))


def _worst(runs, value_of, larger_is_worse: bool):
    """(value, seed, kind, stop) of the worst run by ``value_of(run)``; Nones if there is none.

    ``stop`` is the fault line of a run that stopped before its end (it left the cabin box or the
    air field, or went non-finite), whose values are those up to its stop; "" for a whole run.
    """
    best = (None, None, None, "")
    for r in runs:
        v = value_of(r)
        if v is None:
            v = math.inf if larger_is_worse else -math.inf
        if best[0] is None or (v > best[0] if larger_is_worse else v < best[0]):
            best = (v, r[1], r[0], r[4] if r[3] != 0 else "")
    return best


def measured(point: Point) -> dict:
    """The confirmed values of one point: worst over its seeds.

    Returns, for each of ``margin_force_x`` .. ``margin_torque_z``, ``margin_direction``,
    ``runaway_energy``, ``peak_speed``, ``hold_rms``, ``station_kept`` (runs that left the
    cabin box), ``step_settling`` and ``step_overshoot``, its worst value and, under
    ``seed_<key>`` and ``kind_<key>``, the seed and the run kind (hold or step) that gave it,
    and under ``stop_<key>`` the fault line of that run if it stopped before its end ("" if not);
    plus ``fault`` (the first non-finite fault) and ``left`` (the first run that left the box).
    Margins and errors of a run that stopped are those up to its stop; a step that did not
    settle has an infinite settling time. With wheels enabled also ``wheel_speed`` (the largest
    peak speed / limit, holds and steps), ``dumping_margin_x`` .. ``_z`` and ``wheel_dump_time``
    (None: a full wheel is never emptied).
    """
    out: dict = {"fault": "", "left": ""}
    holds = [r for r in point.runs if r[0] == "hold"]
    steps = [r for r in point.runs if r[0] == "step"]
    for _, _, _, status, fault, _ in point.runs:
        if status == 1 and not out["fault"]:
            out["fault"] = fault
        if status == 2 and not out["left"]:
            out["left"] = fault

    def put(key, runs, value_of, larger_is_worse):
        v, seed, kind, stop = _worst(runs, value_of, larger_is_worse)
        out[key], out[f"seed_{key}"], out[f"kind_{key}"] = v, seed, kind
        out[f"stop_{key}"] = stop

    for i, key in enumerate(f"margin_{k}_{a}" for k in ("force", "torque") for a in "xyz"):
        part = "force" if i < 3 else "torque"
        put(key, holds, lambda r, i=i, part=part: r[2]["margin"][part][i % 3], False)
    if holds:
        from .. import params

        lo, hi = params.thruster_bounds(point.scenario)
        b = params.allocation_map(point.scenario)

        def lam(r):  # the smallest directional margin over the run (up to its stop)
            rec = r[5]
            w = np.concatenate([rec["force_total"], rec["torque_total"]], axis=-1)
            w = w[np.all(np.isfinite(w), axis=-1)]
            if not len(w):
                return math.inf
            picks = set(np.linspace(0, len(w) - 1, min(DIRECTION_SAMPLES, len(w))).astype(int))
            picks |= set(np.argmax(np.abs(w), axis=0).tolist())
            return min(directional_margin(b, lo, hi, w[k]) for k in sorted(picks))

        put("margin_direction", holds, lam, False)
        put("runaway_energy", holds[:1], lambda r: r[2]["runaway"]["impact_energy_J"], True)
        out["seed_runaway_energy"] = None  # no noise in it
        put("peak_speed", holds + steps, lambda r: r[2]["peak_speed_m_s"], True)
        put("hold_rms", holds, lambda r: r[2]["rms_position_error_m"], True)
        put(
            "station_kept",
            point.runs[:1],
            lambda r: float(sum(x[3] != 0 for x in point.runs)),
            True,
        )
        left = next((x for x in point.runs if x[3] != 0), None)
        if left is not None:
            out["seed_station_kept"], out["kind_station_kept"] = left[1], left[0]
        if point.scenario.wheels.enabled:
            _wheel_values(put, out, holds, steps)
    if steps:
        put("step_settling", steps, lambda r: r[2]["settling_time_s"], True)
        put("step_overshoot", steps, lambda r: r[2]["overshoot_m"] or 0.0, True)
    return out


def _wheel_values(put, out: dict, holds: list, steps: list) -> None:
    """The wheels' confirmed values (see :func:`measured`), worst over the runs."""

    def inf(v):
        return math.inf if v is None else v

    def wheels(r):
        return r[2]["wheels"]

    put("wheel_speed", holds + steps, lambda r: max(wheels(r)["peak_speed_fraction"]), True)
    for j, a in enumerate("xyz"):
        put(f"dumping_margin_{a}", holds, lambda r, j=j: inf(wheels(r)["dumping_margin"][j]), False)
    put("wheel_dump_time", holds, lambda r: max(map(inf, wheels(r)["full_dump_time_s"])), True)
    if out["wheel_dump_time"] is not None and math.isinf(out["wheel_dump_time"]):
        out["wheel_dump_time"] = None  # never emptied: "not reached", which fails
