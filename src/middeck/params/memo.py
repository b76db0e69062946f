"""The one memo of the program, keyed by what each builder declares that it reads.

A builder turns scenario settings into a bundle or a derived value. It is memoised by
:func:`builder`, which takes the scenario paths it reads (sections such as ``"thrusters"``,
values such as ``"simulation.dt_s"``, or derived values such as ``"cabin.density"``,
:data:`middeck.scenario.keys.DERIVED`). The key is the builder's name with the JSON of exactly
those parts of the scenario, so two scenarios that agree on them share the value and a change
anywhere else cannot make it stale; no list of prefixes decides what is stale.
``tests/test_architecture.py`` traces every builder on the presets and the examples and fails if
one reads a part of the scenario it does not declare.

Callers that hold a point as overrides of one base (the screening model) key by the overrides
that touch the declared reads (:func:`middeck.scenario.keys.touching`) under the base's own key;
:meth:`Memo.get` takes any such key. Values must not be modified by their users: the kernels
only read their parameters, and mutable arrays handed out are marked read-only where shared.
"""

from __future__ import annotations

import functools
import math
import os
from collections import OrderedDict
from collections.abc import Callable

from ..scenario.keys import expand_reads
from ..scenario.schema import Scenario


class Memo:
    """A bounded least-recently-used memo: ``get(key, make)`` makes each key's value once.

    At most ``size`` entries and ``max_bytes`` of the sizes given with large values (``nbytes``
    of :meth:`get`, a host propagation's arrays); the least recently used go first.
    """

    def __init__(self, size: int, max_bytes: float = math.inf):
        self.size = size
        self.max_bytes = max_bytes
        self.data: OrderedDict = OrderedDict()
        self.weights: dict = {}
        self.bytes = 0
        self.hits = 0
        self.misses = 0

    def get(self, key, make: Callable, nbytes: Callable | None = None):
        try:
            self.data.move_to_end(key)
            self.hits += 1
            return self.data[key]
        except KeyError:
            self.misses += 1
            value = make()
            weight = int(nbytes(value)) if nbytes is not None else 0
            if weight > self.max_bytes:
                return value  # too large to keep
            self.data[key] = value
            self.weights[key] = weight
            self.bytes += weight
            while len(self.data) > self.size or self.bytes > self.max_bytes:
                old, _ = self.data.popitem(last=False)
                self.bytes -= self.weights.pop(old)
            return value

    def clear(self) -> None:
        self.data.clear()
        self.weights.clear()
        self.bytes = 0
        self.hits = self.misses = 0


MEMO_MAX_BYTES = 80e6
"""[bytes] the most the memo keeps of large values (host propagations of short runs)."""

MEMO = Memo(65536, MEMO_MAX_BYTES)
"""The program's memo (builders, the host propagation of short runs, the screening model)."""


def _include(reads: tuple[str, ...]) -> dict:
    """pydantic's ``include`` spec for dotted paths (``{"cabin": {"pressure_psi": True}}``)."""
    spec: dict = {}
    for path in expand_reads(reads):
        node = spec
        parts = path.split(".")
        for part in parts[:-1]:
            nxt = node.get(part)
            if nxt is True:
                break
            node = node.setdefault(part, {})
        else:
            node[parts[-1]] = True
    return spec


def _file_stamps(s: Scenario, reads: tuple[str, ...]) -> str:
    """The air field's file size and time when a builder reads it: a rewritten file is read
    again (the settings alone name the file, not its contents)."""
    if not any(r == "disturbances" or r.startswith("disturbances.air_field") for r in reads):
        return ""
    af = s.disturbances.air_field
    if not af.enabled:
        return ""
    try:
        st = os.stat(af.file)
        return f"|{st.st_size}|{st.st_mtime_ns}"
    except OSError:
        return "|missing"


_KEYS: dict = {}
"""(id of the scenario, reads) -> (the scenario, its key): a scenario object that recurs (every
seed of a batch) is serialised once; the object is held, so its id is not reused meanwhile."""


def section_key(s: Scenario, reads: tuple[str, ...]) -> str:
    """The JSON of the parts of ``s`` at ``reads`` (with the air field's file stamps)."""
    got = _KEYS.get((id(s), reads))
    if got is not None and got[0] is s:
        return got[1]
    key = s.model_dump_json(include=_include(reads)) + _file_stamps(s, reads)
    if len(_KEYS) > 4096:
        _KEYS.clear()
    _KEYS[(id(s), reads)] = (s, key)
    return key


READS: dict[str, tuple[str, ...]] = {}
"""Every builder's declared reads, by its qualified name (for the architecture test)."""


def builder(*reads: str, memo: bool = True):
    """Declare a builder of scenario ``s`` (its first argument) that reads ``reads``.

    Further arguments must be hashable; they join the key. With ``memo=False`` the builder only
    declares its reads (a value that must not be shared, such as a loaded air-field block).
    """

    def wrap(fn):
        name = f"{fn.__module__}.{fn.__qualname__}"
        READS[name] = tuple(reads)

        @functools.wraps(fn)
        def memoised(s, *args, **kwargs):
            if not memo:
                return fn(s, *args, **kwargs)
            key = (name, section_key(s, tuple(reads)), _frozen(args), _frozen(kwargs))
            return MEMO.get(key, lambda: fn(s, *args, **kwargs))

        memoised.reads = tuple(reads)
        memoised.unmemoised = fn
        return memoised

    return wrap


def _frozen(v):
    """A hashable form of a builder's further arguments (dicts and lists by value)."""
    if isinstance(v, dict):
        return tuple(sorted((k, _frozen(x)) for k, x in v.items()))
    if isinstance(v, list | tuple):
        return tuple(_frozen(x) for x in v)
    return v


OTHERS: list = []
"""Memos kept apart from :data:`MEMO` (:func:`register`), cleared with it."""


def register(m: Memo) -> Memo:
    """Keep ``m`` apart from the program memo, cleared by :func:`clear` with it."""
    OTHERS.append(m)
    return m


def clear() -> None:
    """Forget every memoised value (the next call of each builder is cold)."""
    MEMO.clear()
    for m in OTHERS:
        m.clear()
    _KEYS.clear()
