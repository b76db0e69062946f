"""Running a sweep on Dask: a LocalCluster by default, or any running cluster by address.

Every block of runs is one task. The task receives the sweep and the resolved base scenario as
plain data, so a remote worker needs no files. The client writes each block to the Zarr store as
its task finishes, and only once: a task that Dask re-runs after losing a worker, or a block that
was already written before an interruption (``--resume``), is not written again. A block whose
task fails (a killed worker, a cancelled or lost future) is submitted again under a new key.

The store is locked for the whole sweep, and created whole with its manifest before the first
block (:class:`middeck.io.outdir.OutputFolder`); the cluster is reached before the store is made,
so a scheduler that is not there leaves nothing behind.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import sys

from .spec import SweepSpec, run_overrides, scenario_for
from .store import block_payload, create, done_blocks, numeric_keys, open_existing, write_block

MAX_ATTEMPTS = 8
"""Times a block is re-submitted after its task fails (a killed worker, a cancelled task)."""


def run_block(spec_data: dict, base: dict, block: int) -> dict:
    """Worker task: integrate one block of runs and return its arrays (see store.block_payload)."""
    from .._version import __version__
    from ..io import faults
    from ..sim.batch import RunSpec, iter_runs
    from ..sim.run import parse_step
    from .spec import SweepSpec

    faults.point("task")  # crash tests: a worker that dies while it flies the block
    spec = SweepSpec.model_validate(spec_data)
    lo = block * spec.block_size
    hi = min(lo + spec.block_size, spec.total_runs)
    step = parse_step(spec.step)
    specs, overrides = [], []
    for i in range(lo, hi):
        s = scenario_for(spec, base, i)
        specs.append(RunSpec(s, s.simulation.seed, step))
        overrides.append(run_overrides(spec, i))
    results = list(iter_runs(specs, spec.record, spec.record_every, block_size=len(specs)))
    return block_payload(results, spec, numeric_keys(spec), overrides, __version__)


def _client(workers: int | None, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return contextlib.nullcontext(), Client(scheduler, timeout="30s")
    cluster = LocalCluster(
        n_workers=workers or 2,
        threads_per_worker=1,
        processes=True,
        scheduler_port=0,  # any free port: never a fixed one
        dashboard_address=":0",  # the scheduler serves HTTP even without a dashboard: any port
        worker_dashboard_address=None,
        silence_logs=40,
    )
    return cluster, Client(cluster)


def run_sweep(
    spec: SweepSpec,
    base: dict,
    text: str,
    out,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
    force: bool = False,
    on_block=None,
) -> dict:
    """Run (or resume) a sweep into a Zarr store. Returns a short report.

    ``out`` is the store's path, or an :class:`~middeck.io.outdir.OutputFolder` already checked
    for it. ``on_block(n)``, if given, is called after each block is written with the number of
    blocks written so far (progress; the cluster test kills a worker from it). Raises
    :class:`~middeck.io.outdir.OutputError` for a store that cannot be written (in use, not a
    sweep store, not middeck's, or one made for another sweep or base scenario).
    """
    from ..io import faults
    from ..io.outdir import OutputError, OutputFolder

    folder = (
        out
        if isinstance(out, OutputFolder)
        else OutputFolder(out, "sweep", force=force, resume=resume)
    )
    first = scenario_for(spec, base, 0)
    n_time = first.simulation.steps // spec.record_every + 1
    with folder:
        if folder.resuming:
            try:
                g = open_existing(folder.path, spec, base)
            except ValueError as exc:
                raise OutputError(f"{folder.option}: {exc}") from None
        cluster, client = _client(workers, scheduler)  # reached before a store is made
        try:
            if not folder.resuming:
                from ..scenario.loader import validate

                create(
                    folder.path,
                    spec,
                    base,
                    text,
                    n_time,
                    len(first.thrusters.units),
                    validate(base).to_toml(),
                )
                folder.commit()
                g = open_existing(folder.path, spec, base)
            return _run_blocks(spec, base, g, client, quiet, faults, on_block)
        finally:
            client.close()
            with contextlib.suppress(Exception):
                cluster.close()


def _run_blocks(spec, base, g, client, quiet, faults, on_block) -> dict:
    from dask.distributed import KilledWorker, as_completed
    from tqdm import tqdm

    n_blocks = math.ceil(spec.total_runs / spec.block_size)
    todo = [k for k in range(n_blocks) if k not in done_blocks(g)]
    skipped = n_blocks - len(todo)
    report = {
        "runs": spec.total_runs,
        "blocks": n_blocks,
        "skipped_blocks": skipped,
        "written_blocks": 0,
    }
    if not todo:
        return report
    bar = tqdm(
        total=spec.total_runs,
        initial=skipped * spec.block_size if skipped else 0,
        disable=quiet or not sys.stderr.isatty(),
        unit="run",
        desc="sweep",
        file=sys.stderr,
    )
    written: set[int] = set(done_blocks(g))
    spec_data = spec.model_dump(mode="json")
    tag = spec.fingerprint(base)

    def submit(k: int, attempt: int):
        # the base scenario travels with each task (a few kB), so no data lives only on a worker
        return client.submit(
            run_block, spec_data, base, k, pure=False, key=f"middeck-block-{tag}-{k}-{attempt}"
        )

    try:
        pending = {}
        for k in todo:
            pending[submit(k, 0)] = (k, 0)
        queue = as_completed(list(pending))
        for fut in queue:
            k, attempt = pending.pop(fut)
            try:
                payload = fut.result()
            except KilledWorker:
                # the scheduler already gave the block to a fresh worker allowed-failures times
                # and each one died: a crash (a segmentation fault, the out-of-memory killer);
                # another attempt would die the same way
                raise _worker_died(spec, k, n_blocks) from None
            except (Exception, asyncio.CancelledError):
                # a lost worker, a cancelled or lost future: run the block again, a few times
                if attempt >= MAX_ATTEMPTS:
                    raise
                retry = submit(k, attempt + 1)
                pending[retry] = (k, attempt + 1)
                queue.add(retry)
                continue
            if k not in written:
                write_block(g, k, payload)
                written.add(k)
                report["written_blocks"] += 1
                faults.point("block")  # crash-safety tests: a kill between two blocks
                if on_block is not None:
                    on_block(report["written_blocks"])
            bar.update(len(payload["seed"]))
    finally:
        bar.close()
    return report


def _worker_died(spec, k: int, n_blocks: int):
    """The exit-3 fault for block k, whose workers died: it names the block's runs."""
    import dask

    from ..sim.survey import WorkerDied, worker_died_message

    lo = k * spec.block_size
    hi = min(lo + spec.block_size, spec.total_runs) - 1
    runs = f"run {lo}" if hi == lo else f"runs {lo}-{hi}"
    attempts = int(dask.config.get("distributed.scheduler.allowed-failures", 3)) + 1
    message = worker_died_message(f"sweep: {runs} (block {k} of {n_blocks})", attempts)
    return WorkerDied(
        message + "; the store keeps the blocks written so far, and `--resume` runs the rest",
        run=lo,
    )
