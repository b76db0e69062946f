"""The seed-independent pieces of a run's set-up, kept between calls in the program's memo.

A batch of runs, and a session that simulates the same scenario again (another seed, another
reference step), share the loop and free-flyer parameters, the host configuration, the static
parts of the summary and, for runs short enough, the whole host propagation. Each is a builder
memoised by what it reads (:mod:`middeck.params.memo`), so a sweep over the disturbances shares
the loop's bundles and a sweep over the thrusters shares the host; :func:`clear_caches` forgets
them all. The kernels only read these values, and a run's outputs are copies, so sharing them
changes no bit.
"""

from __future__ import annotations

import copy

from .. import params
from ..core.sources import HOST_STATE
from ..engine.host import propagate_host
from ..params import memo
from ..params.memo import builder
from ..scenario.schema import Scenario
from . import requirements as rq

HOST_MEMO_MAX_STEPS = 20_000
"""Longest run (in steps) whose whole host propagation :func:`iter_runs` keeps for later calls
(20 000 steps hold about 18 MB of host series, 912 bytes a step; the memo keeps at most
:data:`middeck.params.memo.MEMO_MAX_BYTES` of them)."""

STATIC_READS = ("thrusters", "cabin", "freeflyer", "requirements")
"""What the static parts of the summary (authority, runaway, speed limit, air system) read."""


def clear_caches() -> None:
    """Forget every value kept between calls (the builders', the host propagations)."""
    params.clear()


@builder(*params.FLYER_READS)
def _kept_flyer_params(s: Scenario, duration: float):
    return params.flyer_params(s, duration)


@builder(*HOST_STATE)
def _host_config_and_key(s: Scenario):
    cfg = params.host_config(s)
    return cfg, cfg.key()


@builder(*STATIC_READS)
def _static(s: Scenario) -> dict:
    return {
        "authority": params.axis_authority(s),
        "runaway": rq.runaway(s),
        "speed_limit_m_s": rq.speed_limit(s),
        "air_system": rq.air_system(s),
    }


class SetupCache:
    """The set-up values of a batch's runs, from the program's memo (see the module notes)."""

    def loop_params(self, s: Scenario, step):
        return params.loop_params(s, step)

    def flyer_params(self, s: Scenario):
        """The free-flyer's kernel parameters; not kept with an air field, whose loaded blocks
        (up to ``air_field.max_memory_mb`` each) the field loader's own bounded cache holds."""
        duration = s.simulation.steps * s.simulation.dt_s
        if s.disturbances.air_field.enabled:
            return params.flyer_params(s, duration)
        return _kept_flyer_params(s, duration)

    def host_config(self, s: Scenario):
        """(HostConfig, its key)."""
        return _host_config_and_key(s)

    def static_summary(self, s: Scenario) -> dict:
        static = _static(s)
        # copies: a run's summary may be changed by its user
        return {
            "authority": static["authority"].copy(),
            "runaway": dict(static["runaway"]),
            "speed_limit_m_s": static["speed_limit_m_s"],
            "air_system": copy.deepcopy(static["air_system"]),
        }


def _nbytes(value) -> int:
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.nbytes
    if isinstance(value, tuple | list):
        return sum(_nbytes(v) for v in value)
    return 0


def host_series(cfg, key, n, dt, k0, state, whole):
    """The host over steps ``k0 .. k0 + n`` and its end state; a whole run's is kept (bounded)."""
    if whole and n <= HOST_MEMO_MAX_STEPS:
        make = lambda: propagate_host(cfg, n, dt)  # noqa: E731
        return memo.MEMO.get(("host_series", key, n, dt), make, _nbytes)
    return propagate_host(cfg, n, dt, start_step=k0, state=state)
