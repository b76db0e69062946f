"""The layers (docs/design.md): what may import what, and the declarations they rest on.

From the bottom: ``data`` and ``bundles`` (facts and field tables, importing nothing of middeck's),
``core`` (physics), ``engine`` (the integrators), ``quantities`` (design quantities of bundles),
``io`` and
``scenario`` (files and settings as data), ``airflow`` (field files), ``params`` (settings to
bundles), ``sim``, ``plots``, ``sweep``, ``verification``, ``reporting``, ``cli``.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "middeck"

LOW = {"data", "bundles"}
PHYSICS = {"core", "engine", "quantities"}
ALLOWED = {
    "data": set(),
    "bundles": set(),
    "core": {"data", "bundles"},
    "engine": {"core", "data", "bundles"},
    "quantities": {"core", "engine", "data", "bundles"},
    "io": {"core", "data", "_version"},
    "scenario": {"core", "data", "io"},
    "airflow": {"core", "data", "io", "_version"},
    "params": {"scenario", "core", "engine", "quantities", "bundles", "data", "airflow", "io"},
    "sim": {
        *("params", "scenario", "core", "engine", "quantities", "bundles", "data", "io"),
        "_version",
    },
    "plots": {"sim", "params", "scenario", "core", "engine", "quantities", "bundles", "data", "io"},
    "sweep": {
        *("sim", "params", "scenario", "core", "engine", "quantities", "bundles", "data", "io"),
        "_version",
    },
    "verification": {
        *("sweep", "sim", "params", "scenario", "core", "engine", "quantities", "bundles", "data"),
        *("io", "_version"),
    },
    "synthesis": {
        *("verification", "sweep", "sim", "params", "scenario", "core", "engine"),
        *("quantities", "bundles", "data", "io", "_version"),
    },
    "warmup": {"sim", "params", "scenario", "core", "engine", "bundles", "data"},
    "reporting": {
        *("synthesis", "verification", "sweep", "plots", "sim", "params", "scenario", "core"),
        "engine",
        *("quantities", "bundles", "data", "io", "airflow", "warmup", "_version"),
    },
    "cli": None,  # the top: anything
    "__main__": None,
    "__init__": None,
    "_version": set(),
}
"""Each package (or top-level module) with the packages it may import (None: any)."""
ONLY_CONSTANTS = {"scenario", "io", "airflow"}
"""Packages that may take from the physics core its constants only (``core.constants``)."""
THIRD_PARTY_FORBIDDEN = (
    "pydantic",
    "matplotlib",
    "xarray",
    "tomllib",
    "tomli_w",
    "argparse",
    "dask",
    "zarr",
    "plotly",
    "jinja2",
)
"""Libraries of configuration, plotting and I/O that the physics layers never import."""


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, 0
        elif isinstance(node, ast.ImportFrom):
            yield (node.module or ""), node.level


def _targets(f: Path):
    """The middeck modules a file imports (at the top or inside functions), as dotted names."""
    parts = list(f.relative_to(SRC.parent).with_suffix("").parts)
    package = parts if f.name == "__init__.py" else parts[:-1]
    for node in ast.walk(ast.parse(f.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join([*base, *(node.module.split(".") if node.module else [])])
            else:
                target = node.module or ""
            if target.startswith("middeck"):
                yield target, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("middeck"):
                    yield a.name, []


def _package(f: Path) -> str:
    rel = f.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def test_every_package_has_a_place_in_the_layers():
    found = {_package(f) for f in SRC.rglob("*.py")}
    assert found <= set(ALLOWED), sorted(found - set(ALLOWED))


def test_each_layer_imports_only_the_layers_below_it():
    bad = []
    for f in SRC.rglob("*.py"):
        me = _package(f)
        allowed = ALLOWED[me]
        if allowed is None:
            continue
        for target, _names in _targets(f):
            parts = target.split(".")
            if len(parts) < 2 or parts[1] == me:
                continue
            other = parts[1]
            if other not in allowed:
                bad.append(f"{f.relative_to(SRC)} imports {target}")
            elif me in ONLY_CONSTANTS and other == "core":
                if not (target == "middeck.core.constants" or parts[2:3] == ["constants"]):
                    bad.append(f"{f.relative_to(SRC)} imports physics: {target}")
    assert not bad, bad


def test_the_physics_layers_import_no_configuration_plotting_or_io_library():
    bad = []
    for pkg in (*PHYSICS, *LOW):
        for f in (SRC / pkg).rglob("*.py"):
            for name, level in _imports(f):
                if level == 0 and name.split(".")[0] in THIRD_PARTY_FORBIDDEN:
                    bad.append(f"{f.relative_to(SRC)}: {name}")
    assert not bad, bad


def test_nothing_but_the_cli_imports_the_cli_or_the_report():
    bad = []
    for f in SRC.rglob("*.py"):
        me = _package(f)
        for target, _ in _targets(f):
            other = target.split(".")[1] if "." in target else ""
            if other == "cli" and me not in ("cli", "__main__"):
                bad.append(f"{f.relative_to(SRC)} imports the CLI")
            if other == "reporting" and me not in ("reporting", "cli", "__init__"):
                bad.append(f"{f.relative_to(SRC)} imports the report")
    assert not bad, bad


def test_every_registry_source_has_a_scenario_toggle(dice):
    from middeck.core import sources

    for name in sources.NAMES:
        table = getattr(dice.disturbances, name)
        assert isinstance(table.enabled, bool), name
    assert set(sources.all_off()) == {f"disturbances.{n}.enabled" for n in sources.NAMES}


def test_source_names_are_listed_only_in_the_registry():
    # Define once, derive everywhere: no sequence literal in the package spells out the sources.
    from middeck.core import sources

    names = set(sources.NAMES)
    bad = []
    for f in SRC.rglob("*.py"):
        if f.name == "sources.py" and f.parent.name == "core":
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Tuple | ast.List | ast.Set):
                held = [
                    e.value
                    for e in node.elts
                    if isinstance(e, ast.Constant) and isinstance(e.value, str)
                ]
                if len(names.intersection(held)) >= 3:
                    bad.append(f"{f.relative_to(SRC)}:{node.lineno}")
    assert not bad, f"source lists outside core/sources.py: {bad}"


def _module_graph():
    """Module -> the middeck modules it imports (at the top or inside functions)."""
    graph = {}
    for f in SRC.rglob("*.py"):
        rel = f.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        package = parts if f.name == "__init__.py" else parts[:-1]
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - node.level + 1]
                    target = ".".join([*base, *(node.module.split(".") if node.module else [])])
                else:
                    target = node.module or ""
                if target.startswith("middeck"):
                    deps.add(target)
                    for a in node.names:  # `from . import x` names a module
                        deps.add(f"{target}.{a.name}")
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.startswith("middeck"))
        graph[name] = deps
    return {k: {d for d in v if d in graph and d != k} for k, v in graph.items()}


def test_no_import_circles_between_modules():
    # No circles, not even through imports inside functions: the shared part moves down a layer
    # (scenario/errors, keys and toml_out under loader and schema; sim/loop under run and batch).
    # Package __init__ modules that re-export their submodules are left out.
    graph = _module_graph()
    inits = {
        f"middeck.{p.parent.relative_to(SRC).as_posix().replace('/', '.')}".rstrip(".")
        for p in SRC.rglob("__init__.py")
    }
    inits.add("middeck")
    graph = {k: v - inits for k, v in graph.items() if k not in inits}
    cycles = []
    state = {}

    def visit(n, stack):
        state[n] = 1
        stack.append(n)
        for d in sorted(graph.get(n, ())):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d) :] + [d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [])
    assert not cycles, [" -> ".join(c) for c in cycles]


# --------------------------------------------------------------------------- bundles
def test_every_bundle_field_has_a_unit_and_every_vector_a_frame_suffix():
    from middeck.bundles import FRAMES, NON_PHYSICAL, all_bundles

    bundles = all_bundles()
    assert {b.__name__ for b in bundles} >= {
        "HostConfig",
        "FlyerParams",
        "AirFieldParams",
        "ActuatorParams",
        "AirSystemParams",
        "ControlParams",
        "WheelParams",
        "ThrusterSet",
    }
    bad = []
    for b in bundles:
        names = [f.name for f in b.FIELDS]
        real = list(getattr(b, "_fields", None) or b.__dataclass_fields__)
        if names != real:
            bad.append(f"{b.__name__}: the type's fields are not its table's")
        for f in b.FIELDS:
            if not f.unit.strip() or not f.meaning.strip() or not f.shape.startswith("("):
                bad.append(f"{b.__name__}.{f.name}: unit, shape and meaning are required")
            if f.unit in set(NON_PHYSICAL) - {"1"} and f.frame:
                bad.append(f"{b.__name__}.{f.name}: a frame on a {f.unit}")
            if f.is_vector:
                if not f.frame or not all(c in FRAMES for c in f.frame):
                    bad.append(f"{b.__name__}.{f.name}: a vector needs its frame")
                elif not (f.name.endswith(f"_{f.frame}") or f.name.startswith(f"dcm_{f.frame}")):
                    bad.append(f"{b.__name__}.{f.name}: the name must end in _{f.frame}")
    assert not bad, bad


def test_the_field_table_check_can_fail():
    # the check above reads the declarations: a vector without its frame is caught
    from middeck.bundles import Field, bundle

    b = bundle("T", (Field("r_home", "m", "(3,)", "a vector with no frame"),), "test", __name__)
    f = b.FIELDS[0]
    assert f.is_vector and f.frame is None


# --------------------------------------------------------------------------- builders' reads
class _Recorder:
    """A scenario (or one of its sections) that records the dotted path of every value read."""

    def __init__(self, model, path: str, log: set):
        object.__setattr__(self, "_m", model)
        object.__setattr__(self, "_p", path)
        object.__setattr__(self, "_log", log)

    def __getattr__(self, name):
        from pydantic import BaseModel

        value = getattr(self._m, name)
        path = f"{self._p}.{name}" if self._p else name
        if name in ("model_dump_json", "model_dump", "to_dict"):  # a memo key, not a read
            return value
        func = getattr(type(self._m), name, None)
        if callable(func) and not isinstance(func, type) and name not in type(self._m).model_fields:
            import functools

            return functools.partial(func, self)  # a method: its reads go through the recorder
        if isinstance(value, BaseModel):
            return _Recorder(value, path, self._log)
        self._log.add(path)
        return value


def _covered(path: str, reads) -> bool:
    """The path lies in a declared read (a section, a value, or a derived value's settings)."""
    from middeck.scenario.keys import expand_reads

    declared = (*reads, *expand_reads(reads))
    return any(path == r or path.startswith((r + ".", r + "[")) for r in declared)


CASES = [
    ("preset", "dice-shuttle-1997"),
    ("preset", "iss-freeflyer"),
    ("file", "examples/dice-air-system.toml"),
    ("file", "examples/dice-wheels.toml"),
    ("file", "examples/iss-air-system.toml"),
]


@pytest.mark.parametrize("case", CASES, ids=[c[1] for c in CASES])
def test_every_builder_reads_only_what_it_declares(case, monkeypatch):
    # Every builder runs through a recording scenario with the memo off (so that the builders
    # it calls run too and their reads count as its own): a path it reads outside its declared
    # reads would let the one memo serve a stale value.
    import middeck
    from middeck import params
    from middeck.params import memo

    kind, name = case
    root = Path(__file__).resolve().parents[1]
    s = middeck.preset(name) if kind == "preset" else middeck.load_scenario(root / name)
    import middeck.sim.setup_cache  # noqa: F401  (its builders are declared on import)

    monkeypatch.setattr(memo, "MEMO", memo.Memo(0))
    calls = {
        "middeck.params.host.host_config": lambda r: params.host_config(r),
        "middeck.params.flyer.flyer_params": lambda r: params.flyer_params(r),
        "middeck.params.air_field.air_field_params": lambda r: params.air_field_params(r),
        "middeck.params.thrusters.air_system_params": lambda r: params.air_system_params(r),
        "middeck.params.thrusters.failed_valve_positions": params.failed_valve_positions,
        "middeck.params.thrusters.thruster_geometry": params.thruster_geometry,
        "middeck.params.thrusters.thruster_set": params.thruster_set,
        "middeck.params.thrusters._axis_authority": params.axis_authority,
        "middeck.params.thrusters._wheel_authority_along": params.wheel_authority_along,
        "middeck.params.thrusters.deadband_wrench": params.deadband_wrench,
        "middeck.params.thrusters.plenum_limits": params.plenum_limits,
        "middeck.params.thrusters.actuator_params": params.actuator_params,
        "middeck.params.control.control_params": params.control_params,
        "middeck.params.control.loop_params": params.loop_params,
        "middeck.params.wheels.wheel_params": params.wheel_params,
        "middeck.params.wheels.loop_wheel_params": params.loop_wheel_params,
        "middeck.sim.setup_cache._kept_flyer_params": lambda r: params.flyer_params(r, 420.0),
        "middeck.sim.setup_cache._host_config_and_key": params.host_config,
    }
    assert set(calls) <= set(memo.READS), set(calls) - set(memo.READS)
    bad = []
    for builder, call in calls.items():
        if "air_system" in builder or "plenum" in builder:
            if s.thrusters.air_system is None or (
                "plenum" in builder and s.thrusters.model != "plenum"
            ):
                continue
        log: set = set()
        call(_Recorder(s, "", log))
        reads = memo.READS[builder]
        stray = sorted(p for p in log if not _covered(p, reads))
        if stray:
            bad.append(f"{builder} reads {stray} beyond {reads}")
    assert not bad, bad


def test_the_reads_check_can_fail(dice):
    # a builder that reads the cabin's pressure but declares only the orbit is caught
    log: set = set()
    rec = _Recorder(dice, "", log)
    _ = rec.cabin.pressure_psi, rec.orbit.altitude_km
    assert not _covered("cabin.pressure_psi", ("orbit",))
    assert _covered("cabin.pressure_psi", ("cabin.density",))
    assert _covered("orbit.altitude_km", ("orbit",)) and log == {
        "cabin.pressure_psi",
        "orbit.altitude_km",
    }


# --------------------------------------------------------------------------- the path of a run
def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def test_a_warm_simulate_enters_each_layer_a_few_times_and_crosses_scenario_and_physics_twice():
    # sys.setprofile over middeck.simulate of a preset with warm caches: every call into a
    # middeck module from another module counts as an entry. The parameters come whole from
    # the memo (no builder re-entered per piece), the scenario is read a few times, and the
    # scenario layer and the physics core meet at most twice (they do not call each other).
    import collections
    import sys

    import middeck
    from middeck.sim.batch import default_record

    s = middeck.preset("dice-shuttle-1997")
    middeck.simulate(s)
    middeck.simulate(s)
    entries: collections.Counter = collections.Counter()
    crossings = 0

    def profile(frame, event, arg):
        nonlocal crossings
        if event != "call":
            return
        m = frame.f_globals.get("__name__", "")
        back = frame.f_back
        caller = back.f_globals.get("__name__", "") if back is not None else ""
        if m.startswith("middeck") and m != caller:
            entries[m] += 1
            if caller.startswith("middeck"):
                pair = {_layer(caller), _layer(m)}
                if "scenario" in pair and pair & {"core", "engine", "quantities", "bundles"}:
                    crossings += 1

    sys.setprofile(profile)
    try:
        middeck.simulate(s)
    finally:
        sys.setprofile(None)
    by_layer: collections.Counter = collections.Counter()
    for m, n in entries.items():
        by_layer[_layer(m)] += n
    per_variable = 2 * len(default_record(s))  # the Dataset is assembled variable by variable
    assert by_layer["params"] <= 6, entries
    assert by_layer["scenario"] <= 4, entries
    assert by_layer["engine"] <= 6 and by_layer["quantities"] <= 4, entries  # margins, runaway
    assert entries["middeck.sim.setup_cache"] <= 6, entries
    assert all(n <= 3 + per_variable for n in entries.values()), entries
    assert crossings <= 2, crossings


# --------------------------------------------------------------------------- one home per rule
BLOCK = 9
"""A repeated block is this many normalised lines (more than 8) found twice in src/."""


def _normalised_lines(f: Path) -> list[tuple[int, str]]:
    """(line number, text) with comments, blank lines, lone brackets, imports, argparse
    options and pydantic field declarations left out, and white space stripped."""
    text = f.read_text()
    skip: set[int] = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import | ast.ImportFrom):
            skip.update(range(node.lineno, node.end_lineno + 1))
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_argument":
            skip.update(range(node.lineno, node.end_lineno + 1))
        if isinstance(node, ast.AnnAssign) and isinstance(node.value, ast.Call):
            if getattr(node.value.func, "id", None) == "Field":  # a pydantic field
                skip.update(range(node.lineno, node.end_lineno + 1))
    out = []
    for i, raw in enumerate(text.split("\n"), 1):
        s = raw.strip()
        if i in skip or not s or s.startswith("#"):
            continue
        if s in ("(", ")", "[", "]", "{", "}", "),", "],", "},", '"""', "else:", "try:"):
            continue
        out.append((i, s))
    return out


def test_no_block_of_more_than_eight_lines_is_written_twice():
    seen: dict[tuple, tuple[Path, int]] = {}
    repeats = []
    for f in sorted(SRC.rglob("*.py")):
        lines = _normalised_lines(f)
        for k in range(len(lines) - BLOCK + 1):
            window = tuple(s for _, s in lines[k : k + BLOCK])
            here = (f, lines[k][0])
            first = seen.setdefault(window, here)
            if first != here and not (first[0] == f and abs(first[1] - here[1]) < BLOCK):
                repeats.append(f"{first[0].relative_to(SRC)}:{first[1]} ~ "
                               f"{f.relative_to(SRC)}:{here[1]}")  # fmt: skip
    assert not repeats, repeats[:10]


def test_the_repeat_check_finds_a_copied_block(tmp_path):
    block = "\n".join(f"x{i} = f({i}) + g({i})" for i in range(10))
    f = tmp_path / "a.py"
    f.write_text(block + "\n\n" + block + "\n")
    lines = _normalised_lines(f)
    windows = [tuple(s for _, s in lines[k : k + BLOCK]) for k in range(len(lines) - BLOCK + 1)]
    assert len(windows) != len(set(windows))
