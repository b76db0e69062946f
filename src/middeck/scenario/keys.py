"""Dotted key paths (``host.surfaces[2].area_m2``), overrides and ``--set`` values.

Plain dict operations: nothing here knows the schema.
"""

from __future__ import annotations

import copy
import re
import sys
import tomllib
from typing import Any

from .errors import ScenarioError, split_path


def apply_overrides(data: dict, overrides: dict[str, Any]) -> dict:
    """Set each dotted ``path`` to its value in a copy of ``data``; missing tables are created."""
    out = copy.deepcopy(data)
    for path, value in overrides.items():
        parts = split_path(path)
        node: Any = out
        for i, part in enumerate(parts[:-1]):
            nxt = parts[i + 1]
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    raise ScenarioError(path, f"index [{part}] is out of range")
                node = node[part]
                continue
            if not isinstance(node, dict):
                raise ScenarioError(path, f"{part!r} is not a table")
            if part not in node:
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ScenarioError(path, f"index [{last}] is out of range")
            node[last] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            raise ScenarioError(path, "is not inside a table")
    return out


MAX_DEPTH = 32
"""The deepest nesting of arrays and tables accepted in a scenario, a sweep file or a ``--set``."""


def _depth(value, level: int = 0) -> int:
    if level > MAX_DEPTH:
        return level
    if isinstance(value, dict):
        return max((_depth(v, level + 1) for v in value.values()), default=level + 1)
    if isinstance(value, list):
        return max((_depth(v, level + 1) for v in value), default=level + 1)
    return level


_BARE = re.compile(r"[A-Za-z0-9_\-.:+]+")
"""A word a ``--set`` value may give without quotes."""


def _word(text: str):
    """One item of a bare list: its TOML value when it has one (1, 2.5, true), else the word."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(text: str) -> tuple[str, Any]:
    """Parse a command-line override ``key.path=value``; the value is a TOML value.

    A bare word that is not valid TOML (``--set host.rotation=ideal_hold``) is taken as a string,
    and so is each bare word of a list (``thrusters.failed=[PM1-1]``, ``fans_on=F1,F5``).
    """
    if "=" not in text:
        raise ScenarioError(text, "an override must look like key.path=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    raw = raw.strip()
    split_path(key)
    shown = raw if len(raw) <= 60 else raw[:57] + "..."
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE.fullmatch(raw):
            return key, raw
        inner = raw[1:-1] if raw.startswith("[") and raw.endswith("]") else raw
        if ("," in raw or inner is not raw) and all(
            _BARE.fullmatch(w.strip()) for w in inner.split(",") if w.strip()
        ):  # a list of bare words: [PM1-1, PM2-3] or F1,F5
            return key, [_word(w.strip()) for w in inner.split(",") if w.strip()]
        raise ScenarioError(
            key,
            f"cannot parse {shown!r} as a TOML value (a number, true/false, a word, "
            '"a string", or a list such as [a, b] or a,b)',
        ) from None
    except RecursionError:
        raise ScenarioError(key, f"arrays or tables nested more than {MAX_DEPTH} deep") from None
    except ValueError:  # an integer beyond Python's digit limit
        digits = sys.get_int_max_str_digits()
        raise ScenarioError(key, f"an integer of more than {digits} digits") from None
    if _depth(value) > MAX_DEPTH:
        raise ScenarioError(key, f"arrays or tables nested more than {MAX_DEPTH} deep")
    return key, value


def deep_merge(base: dict, top: dict) -> dict:
    """``top`` over ``base``: tables merge key by key, everything else is replaced."""
    out = copy.deepcopy(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


DERIVED: dict[str, tuple[str, ...]] = {
    "cabin.density": (
        "cabin.pressure_psi",
        "cabin.reference_pressure_psi",
        "cabin.reference_density_kg_m3",
    ),
}
"""Values that a part may declare it reads (:attr:`middeck.core.sources.Source.reads`) which are
computed from settings: each with the settings it is computed from."""


def _under(key: str, path: str) -> bool:
    """True when the dotted ``key`` and ``path`` overlap: one is the other or lies inside it
    (list indices are part of the path: ``host.surfaces[2].area_m2`` lies in ``host.surfaces``)."""
    if key == path:
        return True
    return key.startswith((path + ".", path + "[")) or path.startswith((key + ".", key + "["))


def expand_reads(reads) -> tuple[str, ...]:
    """The settings a list of reads stands for: derived values replaced by their settings."""
    out: list[str] = []
    for r in reads:
        for p in DERIVED.get(r, (r,)):
            if p not in out:
                out.append(p)
    return tuple(out)


def touching(overrides: dict[str, Any], reads) -> tuple:
    """A cache key: the overrides that can change something read at ``reads``, sorted.

    ``overrides`` are dotted keys relative to one base scenario; ``reads`` are dotted paths of
    what a part reads (sections, values or the derived values of :data:`DERIVED`). Two override
    sets with the same key give a part that reads only ``reads`` the same inputs.
    """
    paths = expand_reads(reads)
    return tuple(
        sorted((k, _frozen(v)) for k, v in overrides.items() if any(_under(k, p) for p in paths))
    )


def _frozen(v):
    if isinstance(v, dict):
        return tuple(sorted((k, _frozen(x)) for k, x in v.items()))
    if isinstance(v, list | tuple):
        return tuple(_frozen(x) for x in v)
    return v
