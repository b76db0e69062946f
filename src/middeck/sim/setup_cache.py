"""The seed-independent pieces of a run's set-up, kept between calls (bounded memos).

A batch of runs, and a session that simulates the same scenario again (another seed, another
reference step), share the loop and free-flyer parameters, the host configuration, the static
parts of the summary and, for runs short enough, the whole host propagation. Each is a function
of the scenario without its name, description and noise seed (:func:`setup_key`), made once and
kept in a least-recently-used memo of bounded size; :func:`clear_caches` forgets them all. The
kernels only read these values, and a run's outputs are copies, so sharing them changes no bit.
"""

from __future__ import annotations

import copy
import json
import os
from collections import OrderedDict

from ..engine.host import propagate_host
from ..scenario import build
from ..scenario.schema import Scenario
from . import requirements as rq


class _Memo:
    """A bounded least-recently-used memo: ``get(key, make)`` returns the value made once per key.

    Values must not be modified by their users (the kernels only read their parameters).
    """

    def __init__(self, size: int):
        self.size = size
        self.data: OrderedDict = OrderedDict()

    def get(self, key, make):
        try:
            self.data.move_to_end(key)
            return self.data[key]
        except KeyError:
            value = make()
            self.data[key] = value
            while len(self.data) > self.size:
                self.data.popitem(last=False)
            return value

    def clear(self) -> None:
        self.data.clear()


def setup_key(s: Scenario) -> str:
    """A cache key of everything in a scenario but its name, description and noise seed.

    The JSON text of pydantic's serialiser (fields in order, so equal scenarios give equal
    text); with an air field, the file's size and modification time too, so that a rewritten
    file is read again.
    """
    key = s.model_dump_json(exclude={"name": True, "description": True, "simulation": {"seed"}})
    af = s.disturbances.air_field
    if af.enabled:
        try:
            st = os.stat(af.file)
            key += f"|{st.st_size}|{st.st_mtime_ns}"
        except OSError:
            key += "|missing"
    return key


_LOOP = _Memo(64)
_FLYER = _Memo(64)
_STATIC = _Memo(64)
_HOST_CONFIG = _Memo(64)
_HOST = _Memo(4)
HOST_MEMO_MAX_STEPS = 20_000
"""Longest run (in steps) whose whole host propagation :func:`iter_runs` keeps for later calls
(20 000 steps hold about 18 MB of host series, 912 bytes a step; four are kept at most)."""


LOOP_SECTIONS = (
    "thrusters",
    "allocation",
    "control",
    "sensor",
    "freeflyer",
    "cabin",
    "wheels",
)
"""The scenario's sections (with ``simulation.dt_s``) that the loop parameters depend on: a
sweep over the disturbances or the host shares them."""
STATIC_SECTIONS = ("thrusters", "cabin", "freeflyer", "requirements")
"""The sections the static parts of the summary (authority, runaway, speed limit, air system)
depend on."""


def clear_caches() -> None:
    """Forget the set-up values and host propagations kept between calls of :func:`iter_runs`."""
    for memo in (_LOOP, _FLYER, _STATIC, _HOST_CONFIG, _HOST):
        memo.clear()
    build.clear_caches()


class SetupCache:
    """The seed-independent pieces of a run's set-up, kept between batches (bounded).

    The free-flyer parameters and the host configuration are keyed by the scenario without its
    name, description and seed (:func:`setup_key`); the loop parameters (per reference step) and
    the static parts of the summary by the sections they depend on (:data:`LOOP_SECTIONS`,
    :data:`STATIC_SECTIONS`).
    """

    def __init__(self):
        self._keys = {}

    def key(self, s: Scenario, sections: tuple | None = None) -> str:
        """:func:`setup_key` of s, or the JSON of only its top-level ``sections``.

        The same scenario object recurs for every seed of a batch: its keys are made once
        (the object is held, so its id is not reused while the batch lasts).
        """
        got = self._keys.get((id(s), sections))
        if got is None or got[0] is not s:
            if sections is None:
                key = setup_key(s)
            else:
                key = s.model_dump_json(include=set(sections)) + f"|{s.simulation.dt_s!r}"
            got = (s, key)
            self._keys[(id(s), sections)] = got
        return got[1]

    def loop_params(self, s: Scenario, step):
        key = (self.key(s, LOOP_SECTIONS), json.dumps(step, sort_keys=True))
        return _LOOP.get(key, lambda: build.loop_params(s, step))

    def flyer_params(self, s: Scenario):
        """The free-flyer's kernel parameters; not kept with an air field, whose loaded blocks
        (up to ``air_field.max_memory_mb`` each) the field loader's own bounded cache holds."""
        duration = s.simulation.steps * s.simulation.dt_s
        if s.disturbances.air_field.enabled:
            return build.flyer_params(s, duration)
        return _FLYER.get(self.key(s), lambda: build.flyer_params(s, duration))

    def host_config(self, s: Scenario):
        """(HostConfig, its key)."""

        def make():
            cfg = build.host_config(s)
            return cfg, cfg.key()

        return _HOST_CONFIG.get(self.key(s), make)

    def static_summary(self, s: Scenario) -> dict:
        static = _STATIC.get(
            self.key(s, STATIC_SECTIONS),
            lambda: {
                "authority": build.axis_authority(s),
                "runaway": rq.runaway(s),
                "speed_limit_m_s": rq.speed_limit(s),
                "air_system": rq.air_system(s),
            },
        )
        # copies: a run's summary may be changed by its user
        return {
            "authority": static["authority"].copy(),
            "runaway": dict(static["runaway"]),
            "speed_limit_m_s": static["speed_limit_m_s"],
            "air_system": copy.deepcopy(static["air_system"]),
        }


def host_series(cfg, key, n, dt, k0, state, whole):
    """The host over steps ``k0 .. k0 + n`` and its end state; a whole run's is kept (bounded)."""
    if whole and n <= HOST_MEMO_MAX_STEPS:
        return _HOST.get((key, n, dt), lambda: propagate_host(cfg, n, dt))
    return propagate_host(cfg, n, dt, start_step=k0, state=state)
