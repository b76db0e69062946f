"""Loading, extending, overriding and validating scenarios, with one-line errors.

A scenario file is TOML data and nothing else. It may start from a preset or another file with
``extends = "dice-shuttle-1997"`` or ``extends = "base.toml"`` (relative to the file); tables are
merged key by key and lists are replaced. Overrides use dotted key paths with optional list indices
(``host.surfaces[2].area_m2``) and TOML values.
"""

from __future__ import annotations

import copy
import difflib
import os
import re
import sys
import tomllib
from importlib import resources
from pathlib import Path

from pydantic import BaseModel, ValidationError

from .errors import ScenarioError, first_error, join_path, split_path
from .keys import MAX_DEPTH, apply_overrides, deep_merge, parse_set
from .schema import Scenario
from .toml_out import dump_toml as _dump_toml

__all__ = [
    "ScenarioError",
    "apply_overrides",
    "deep_merge",
    "dump_toml",
    "list_presets",
    "load_scenario",
    "parse_set",
    "preset",
    "read_csv_table",
    "validate",
]

_split_path = split_path  # the names other modules have used
_join = join_path


def dump_toml(data: dict, model: type[BaseModel] | None = None) -> str:
    """TOML text for a scenario dict, with each key's unit and meaning as a comment."""
    return _dump_toml(data, Scenario if model is None else model)


PRESET_PACKAGE = "middeck.scenario.presets"


# --------------------------------------------------------------------------- presets
def list_presets() -> list[str]:
    """Names of the built-in presets."""
    files = resources.files(PRESET_PACKAGE).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def _preset_text(name: str) -> str:
    if name not in list_presets():
        close = difflib.get_close_matches(name, list_presets(), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ScenarioError("preset", f"unknown preset {name!r}{hint} (allowed: {list_presets()})")
    return resources.files(PRESET_PACKAGE).joinpath(f"{name}.toml").read_text(encoding="utf-8")


def preset(name: str, overrides: dict | None = None) -> Scenario:
    """The built-in preset ``name``, optionally with dotted-path overrides."""
    data = _resolve(_parse_toml(_preset_text(name), f"preset {name}"), None, {f"preset:{name}"})
    return _with_overrides(data, overrides, None, name)


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """Read and validate a scenario file, optionally with dotted-path overrides."""
    from ..io.read import ReadError, read_text

    path = Path(path)
    try:
        text = read_text(path, "scenario file")
    except ReadError as exc:
        raise ScenarioError(str(path), str(exc)) from None
    data = _resolve(_parse_toml(text, str(path)), path.parent, {os.path.realpath(path)})
    return _with_overrides(data, overrides, path.parent, str(path))


def _with_overrides(data: dict, overrides: dict | None, base_dir, source: str) -> Scenario:
    """The scenario of resolved ``data`` with dotted overrides. An override into a list the
    file leaves at its default (``thrusters.units[2].force_scale`` in a scenario that lists no
    thrusters) is applied to the validated scenario's full values."""
    try:
        merged = apply_overrides(data, overrides or {})
    except ScenarioError:
        if not overrides:
            raise
        full = validate(_read_tables(data, base_dir), source=source).to_dict()
        merged = apply_overrides(full, overrides)  # (its tables are read already)
        return validate(merged, source=source)
    return validate(_read_tables(merged, base_dir), source=source)


def _parse_toml(text: str, source: str, where: str | None = None) -> dict:
    """Parse TOML text; every failure is a one-line :class:`ScenarioError`.

    ``where`` (for a file named inside another: ``extends``, ``base``) is the key the error is
    reported under, with the file's name, instead of a key guessed from the failing line.
    """

    def fail(message: str, line: int | None):
        at = f"line {line}" if line else source
        lines = text.splitlines()
        here = lines[line - 1] if line and 0 < line <= len(lines) else ""
        bare = re.match(r"\s*([^\s=\"'#\[]+)\s*=", here)
        odd = [c for c in bare.group(1) if not c.isascii()] if bare else []
        if odd:
            message += (
                f"; a bare key holds only ASCII letters, digits, _ and - (not {odd[0]!r}, "
                f"U+{ord(odd[0]):04X})"
            )
        if where is not None:
            raise ScenarioError(where, f"{source!r}: invalid TOML: {message}") from None
        raise ScenarioError(_toml_error_key(text, at, source), f"invalid TOML: {message}") from None

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        fail(str(exc), int(m.group(1)) if m else _last_line(text))
    except ValueError:  # an integer beyond Python's digit limit
        digits = sys.get_int_max_str_digits()
        m = re.search(f"[0-9_]{{{digits + 1},}}", text)
        line = text.count("\n", 0, m.start()) + 1 if m else None
        fail(
            f"an integer of more than {digits} digits" + (f" (at line {line})" if line else ""),
            line,
        )
    except RecursionError:
        line = _deep_line(text)
        fail(f"arrays or tables nested more than {MAX_DEPTH} deep (at line {line})", line)
    deep = _too_deep(data)
    if deep is not None:
        raise ScenarioError(
            where or deep or source, f"arrays or tables nested more than {MAX_DEPTH} levels deep"
        )
    return data


parse_toml = _parse_toml
"""Parse TOML text with the scenario files' guards (public name, for other TOML inputs)."""


def _last_line(text: str) -> int | None:
    lines = text.splitlines()
    filled = [i for i, ln in enumerate(lines, 1) if ln.strip()]
    return filled[-1] if filled else None


def _deep_line(text: str) -> int:
    """The first line at which brackets and braces (outside strings) nest beyond MAX_DEPTH."""
    depth = 0
    quote = ""
    for lineno, line in enumerate(text.splitlines(), 1):
        for c in line:
            if quote:
                if c == quote:
                    quote = ""
            elif c in "\"'":
                quote = c
            elif c == "#":
                break
            elif c in "[{":
                depth += 1
                if depth > MAX_DEPTH:
                    return lineno
            elif c in "]}":
                depth -= 1
    return 1


def _too_deep(data) -> str | None:
    """The key path of a value nested deeper than MAX_DEPTH, or None (iterative walk)."""
    stack = [(data, 0, [])]
    while stack:
        node, depth, loc = stack.pop()
        if depth > MAX_DEPTH:
            return _join(loc[: MAX_DEPTH // 2])
        if isinstance(node, dict):
            stack.extend((v, depth + 1, [*loc, k]) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, depth + 1, [*loc, i]) for i, v in enumerate(node))
    return None


def _toml_error_key(text: str, message: str, source: str) -> str:
    """Best guess of the key path at a TOML syntax error, from the line it names."""
    lines = text.splitlines()
    m = re.search(r"line (\d+)", message)
    if not m:
        return source
    lineno = int(m.group(1))
    table = ""
    for line in lines[: lineno - 1]:
        h = re.match(r"\s*\[\[?\s*([A-Za-z0-9_.\-\" ]+?)\s*\]\]?\s*(#.*)?$", line)
        if h:
            table = h.group(1).replace('"', "").replace(" ", "")
    here = lines[lineno - 1] if 0 < lineno <= len(lines) else ""
    k = re.match(r'\s*("[^"]*"|[A-Za-z0-9_.\-]+)\s*=', here)
    if k:
        name = k.group(1).strip('"')
        return f"{table}.{name}" if table else name
    return f"{source} line {lineno}"


def _resolve(data: dict, base_dir: Path | None, seen: set[str]) -> dict:
    """Apply ``extends`` recursively: the parent is merged under this file's values."""
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ScenarioError("extends", "must be a preset name or a .toml file (a string)")
    if parent in list_presets() and not parent.endswith(".toml"):
        tag = f"preset:{parent}"
        if tag in seen:
            raise ScenarioError("extends", f"circular extends through {parent!r}")
        parent_data = _resolve(
            _parse_toml(_preset_text(parent), f"preset {parent}"), None, seen | {tag}
        )
    else:
        if not parent.lower().endswith(".toml"):
            raise ScenarioError(
                "extends",
                f"must be a preset name ({', '.join(list_presets())}) or a .toml file "
                f"(got {_short(parent)!r})",
            )
        if base_dir is None:
            raise ScenarioError("extends", f"unknown preset {parent!r} (allowed: {list_presets()})")
        path, text = read_named_toml(parent, base_dir, "extends")
        if path in seen:
            raise ScenarioError("extends", f"circular extends through {parent!r}")
        parent_data = _resolve(
            _parse_toml(text, parent, where="extends"), Path(path).parent, seen | {path}
        )
    return deep_merge(parent_data, data)


def read_named_toml(name: str, folder: Path, key: str) -> tuple[str, str]:
    """(real path, text) of a ``.toml`` file named by ``key`` inside a file in ``folder``.

    Errors say only "cannot read" about a file that cannot be opened (whether it exists or not)
    and never show what a file holds.
    """
    from ..io.read import ReadError, read_text

    if "\0" in name:
        raise ScenarioError(key, f"cannot read {_short(name)!r}")
    path = os.path.realpath(folder / name)
    try:
        return path, read_text(path, "TOML file", suffix=".toml", private=True)
    except ReadError as exc:
        raise ScenarioError(key, _read_message(name, str(exc))) from None


def _read_message(name: str, message: str) -> str:
    """The message for a file named inside another: by the name given, never its target."""
    if message == "cannot read" or message.startswith("must name"):
        return f"cannot read {_short(name)!r}"  # (a link to a file of another kind: the same)
    return f"cannot read {_short(name)!r}: {message}"


def _short(text: str, n: int = 80) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def _read_csv(key: str, name, base_dir: Path | None, parse):
    """``parse(text)`` of the CSV table named at ``key``, relative to the scenario file."""
    if not isinstance(name, str):
        raise ScenarioError(key, "must be a file name (a string)")
    if not name.lower().endswith(".csv"):
        raise ScenarioError(key, f"must name a .csv file (got {_short(name)!r})")
    if base_dir is None:
        raise ScenarioError(
            key,
            "a CSV table needs a scenario file to be relative to; give the table inline instead",
        )
    return read_csv_table(name, base_dir, key, parse)


def _read_tables(data: dict, base_dir: Path | None) -> dict:
    """Read the CSV tables named in the scenario, as data, into the scenario itself; resolve an
    air field's file against the scenario file's folder."""
    data = _read_wheel_table(data, base_dir)
    # an air field's file, like the tables, is relative to the scenario file (issue 15)
    dist = data.get("disturbances") if isinstance(data, dict) else None
    af = dist.get("air_field") if isinstance(dist, dict) else None
    name = af.get("file") if isinstance(af, dict) else None
    if base_dir is not None and isinstance(name, str) and name:
        full = str((base_dir / name).resolve())
        data = apply_overrides(data, {"disturbances.air_field.file": full})
    fc = data.get("thrusters", {}).get("force_curve", {}) if isinstance(data, dict) else {}
    if not isinstance(fc, dict) or fc.get("csv") is None:
        return data
    name = fc["csv"]
    x_m, force_N = _read_csv("thrusters.force_curve.csv", name, base_dir, None)
    check_force_table(x_m, force_N, "thrusters.force_curve.csv", _short(name))
    data = copy.deepcopy(data)
    fc = data["thrusters"]["force_curve"]
    fc.pop("csv")
    fc["source"] = f"CSV {name}"
    fc["valve_position_cm"] = [float(x) * 100.0 for x in x_m]
    fc["force_a_N"] = [float(f) for f in force_N]
    fc.pop("reading_g", None)
    return data


def _read_wheel_table(data: dict, base_dir: Path | None) -> dict:
    """Read the wheels' CSV torque table (``wheels.experiment.table.csv``) into the scenario."""
    wheels = data.get("wheels") if isinstance(data, dict) else None
    exp = wheels.get("experiment") if isinstance(wheels, dict) else None
    table = exp.get("table") if isinstance(exp, dict) else None
    if not isinstance(table, dict) or table.get("csv") is None:
        return data
    from ..io.tables import torque_table_from_csv

    name = table["csv"]
    t, names, u = _read_csv("wheels.experiment.table.csv", name, base_dir, torque_table_from_csv)
    data = copy.deepcopy(data)
    table = data["wheels"]["experiment"]["table"]
    table.pop("csv")
    table["source"] = f"CSV {name}"
    table["time_s"] = [float(x) for x in t]
    table["columns"] = list(names)
    table["torque_Nm"] = [[float(x) for x in row] for row in u]
    return data


def check_force_table(x_m, force_N, key: str, shown: str = "") -> None:
    """A force table read from a CSV file, held to the bounds of ``thrusters.force_curve``
    (positions 0-100 cm at least 0.001 cm apart, forces 0-1000 N, at most 1000 rows): a
    ScenarioError keyed ``key`` naming the entry and the bound."""
    from pydantic import ValidationError

    from .schema import ForceCurveSettings

    data = {
        "valve_position_cm": [float(v) * 100.0 for v in x_m],
        "force_a_N": [float(v) for v in force_N],
    }
    try:
        ForceCurveSettings.model_validate(data)
    except ValidationError as exc:
        err = first_error(exc, ForceCurveSettings, data)
        m = re.match(r"(force_a_N|valve_position_cm)\[(\d+)\]", err.key)
        column = "force" if err.key.startswith("force") else "valve position"
        where = f"the {column} of row {int(m.group(2)) + 1}" if m else f"the {column}s"
        prefix = f"{shown}: " if shown else ""
        raise ScenarioError(key, f"{prefix}{where}: {err.message}") from None


def read_csv_table(name: str, folder: Path | None, key: str, parse=None):
    """``parse(text)`` of the ``.csv`` table ``name`` (relative to ``folder``), or ScenarioError.

    ``parse`` defaults to the force table's :func:`middeck.io.tables.force_table_from_csv`
    (``(valve position [m], force [N])``).
    The file is read with the bounds of :func:`middeck.io.read.read_text`; no error message shows
    what the file holds.
    """
    import csv
    import warnings

    import numpy as np

    from ..io.read import ReadError, read_text
    from ..io.tables import UnknownColumn, force_table_from_csv

    parse = force_table_from_csv if parse is None else parse
    if "\0" in name:
        raise ScenarioError(key, f"cannot read {_short(name)!r}")
    path = os.path.realpath(name if folder is None else folder / name)
    try:
        text = read_text(path, "CSV table", suffix=".csv", private=folder is not None)
    except ReadError as exc:
        if folder is None:  # a file the user named on the command line
            raise ScenarioError(key, str(exc)) from None
        raise ScenarioError(key, _read_message(name, str(exc))) from None
    try:
        with warnings.catch_warnings(), np.errstate(all="raise"):
            warnings.simplefilter("error", RuntimeWarning)
            return parse(text)
    except (ArithmeticError, RuntimeWarning, np.linalg.LinAlgError):
        raise ScenarioError(
            key,
            f"{_short(name)}: the table's numbers are out of range (valve positions 0-100 cm in "
            f"steps of at least 0.001 cm, forces 0-1000 N)",
        ) from None
    except UnknownColumn as exc:
        # named by position only when the file was named inside a scenario (its content is
        # never shown); a file named on the command line is the user's own: its header is shown
        shown = "" if folder is not None else f" ({_short(exc.name, 40)!r})"
        raise ScenarioError(
            key,
            f"{_short(name)}: column {exc.index}{shown} of the header is not a column of the "
            f"table (allowed: {exc.allowed}); remove it",
        ) from None
    except csv.Error as exc:
        reason = (
            f"a field is longer than {csv.field_size_limit()} characters"
            if "field limit" in str(exc)
            else "malformed CSV"
        )
        raise ScenarioError(key, f"{_short(name)}: {reason}") from None
    except ValueError as exc:
        reason = str(exc)
        if reason.startswith("could not convert"):
            reason = "a value is not a number"
        elif reason.startswith("malformed CSV row"):
            reason = "a row has too few values"
        raise ScenarioError(key, f"{_short(name)}: {reason}") from None


# --------------------------------------------------------------------------- overrides
# --------------------------------------------------------------------------- validation
def validate(data: dict, source: str = "scenario") -> Scenario:
    """Validate a nested dict as a :class:`Scenario`, raising :class:`ScenarioError`.

    The error names the first problem; its ``problems`` list every problem pydantic found.
    """
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise first_error(exc, Scenario, data) from None
    except RecursionError:
        raise ScenarioError(source, f"nested more than {MAX_DEPTH} levels deep") from None


def check_step(scenario: Scenario, step: dict | None, key: str = "--step") -> None:
    """Refuse a reference step whose target [m, C] is outside the cabin box."""
    if not step:
        return
    target = [float(step.get(a, 0.0)) for a in "xyz"]
    if scenario.outside_box(target):
        shown = ", ".join(f"{v:g}" for v in target)
        raise ScenarioError(
            key,
            f"the step target ({shown}) m is outside the cabin box {scenario.box_text()} "
            "(cabin.box_min_C_m to cabin.box_max_C_m)",
        )
