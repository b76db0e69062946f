"""middeck: simulate and size the stationkeeping of a free-flyer inside a crewed spacecraft cabin.

Quick start::

    import middeck
    s = middeck.preset("dice-shuttle-1997")
    ds = middeck.survey(s, duration_s=420, dt_s=1.0)
    run = middeck.simulate(s, step="x=0.5")
    middeck.report(s, "report")            # report/index.html

The physics lives in :mod:`middeck.core` (pure functions of numpy arrays), the time stepping in
:mod:`middeck.engine`, the scenario schema in :mod:`middeck.scenario`, and the runs in
:mod:`middeck.sim`.
"""

from . import params  # noqa: F401  (first: it registers the schema's model checks)
from ._version import __version__
from .reporting import report
from .scenario import Scenario, ScenarioError, list_presets, load_scenario, preset


def survey(scenario, duration_s=None, dt_s=None):
    """Open-loop disturbance survey; see :func:`middeck.sim.survey.survey`."""
    from .sim.survey import survey as _survey

    return _survey(scenario, duration_s=duration_s, dt_s=dt_s)


def simulate(
    scenario,
    duration_s=None,
    dt_s=None,
    seed=None,
    step=None,
    on_fault=None,
    runs=None,
    record=None,
    record_every=None,
    block_size=64,
    chunk_steps=20000,
    progress=None,
):
    """Closed-loop 6-DOF run, or a batch with ``runs``; see :func:`middeck.sim.run.simulate`."""
    from .sim.run import simulate as _simulate

    return _simulate(
        scenario,
        duration_s=duration_s,
        dt_s=dt_s,
        seed=seed,
        step=step,
        on_fault=on_fault,
        runs=runs,
        record=record,
        record_every=record_every,
        block_size=block_size,
        chunk_steps=chunk_steps,
        progress=progress,
    )


def verify(scenario, envelope=None, workers=None, scheduler=None, progress=None):
    """Worst case of every requirement over the operating envelope; see
    :func:`middeck.verification.verify`."""
    from .verification import verify as _verify

    return _verify(scenario, envelope, workers=workers, scheduler=scheduler, progress=progress)


__all__ = [
    "Scenario",
    "ScenarioError",
    "__version__",
    "list_presets",
    "load_scenario",
    "preset",
    "report",
    "simulate",
    "survey",
    "verify",
    "design",
    "operating_region",
    "open_sweep",
]


def design(scenario, spec=None, envelope=None, **kwargs):
    """The cheapest design that passes the envelope; see :func:`middeck.synthesis.design`."""
    from .synthesis import design as _design

    return _design(scenario, spec, envelope, **kwargs)


def operating_region(scenario, envelope=None, **kwargs):
    """Where a fixed design passes; see :func:`middeck.synthesis.region.operating_region`."""
    from .synthesis.region import operating_region as _region

    return _region(scenario, envelope, **kwargs)


def open_sweep(path):
    """A sweep store, its swept keys coordinates; see :func:`middeck.sweep.store.open_sweep`."""
    from .sweep.store import open_sweep as _open

    return _open(path)
