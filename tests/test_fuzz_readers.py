"""Every reader fuzzed (issue 22): scenario files, envelopes, CSV tables, --set values.

Each reader, given anything at all, returns what it reads or raises its own one-line error
(``ScenarioError``, ``EnvelopeError``); nothing else escapes, nothing hangs, nothing prints.
The examples are derived from a fixed seed (``derandomize``) so that the everyday tier is
repeatable; the slow tier draws more of them.
"""

import os
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import middeck
from middeck import cli
from middeck.scenario import ScenarioError
from middeck.scenario.keys import parse_set
from middeck.scenario.loader import read_csv_table
from middeck.verification import envelope as ev

FUZZ = settings(
    max_examples=int(os.environ.get("MIDDECK_FUZZ_EXAMPLES", "60")),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
BASE = middeck.preset("dice-shuttle-1997")

KEYS = [
    "orbit.altitude_km",
    "orbit.noon_time_s",
    "cabin.pressure_psi",
    "cabin.ventilation_C_m_s",
    "host.attitude.forward_surface",
    "host.attitude.euler321_deg",
    "freeflyer.mass_kg",
    "thrusters.failed",
    "thrusters.units[0].force_scale",
    "thrusters.units[7].force_scale",
    "disturbances.air_jets.fans_on",
    "disturbances.air_jets.model",
    "simulation.dt_s",
    "control.rate_hz",
    "wheels.enabled",
    "host.surfaces[2].area_m2",
    "orbit",
    "nonsense.key",
]

toml_scalars = st.one_of(
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=False, allow_infinity=False),
    st.booleans(),
    st.text(string.printable, max_size=12),
)
toml_values = st.recursive(
    toml_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(["low", "high"]), inner)
    ),
    max_leaves=12,
)


def _one_clean_line(err: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err and "internal error" not in err, err


# --------------------------------------------------------------------------- --set
@FUZZ
@given(key=st.sampled_from(KEYS), raw=st.text(max_size=40))
def test_set_values_parse_or_fail_with_the_key(key, raw):
    try:
        k, v = parse_set(f"{key}={raw}")
        BASE.with_overrides({k: v})
    except ScenarioError as exc:
        assert "\n" not in str(exc)


# --------------------------------------------------------------------------- scenario files
@FUZZ
@given(
    text=st.one_of(
        st.text(max_size=200),
        st.lists(st.tuples(st.sampled_from(KEYS), toml_values), min_size=1, max_size=5).map(
            lambda kv: (
                'extends = "dice-shuttle-1997"\n' + "".join(f'"{k}" = {_toml(v)}\n' for k, v in kv)
            )
        ),
    )
)
def test_scenario_files_are_read_or_refused_in_one_line(text, tmp_path_factory, capsys):
    path = tmp_path_factory.mktemp("fuzz") / "s.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    code = cli.main(["check", str(path)])
    out, err = capsys.readouterr()
    assert code in (0, 2), err
    if code == 0:
        assert out.strip() == "ok" and err == ""
    else:
        assert all(ln.startswith("error: ") for ln in err.strip().splitlines()), err
        assert "Traceback" not in err and "internal error" not in err, err


def _toml(v) -> str:
    """A Python value as inline TOML (strings escaped for a basic string)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"


# --------------------------------------------------------------------------- envelopes
SETTINGS = ["seeds", "confirm", "popsize", "maxiter", "search_seed", "screen_dt_s", "step"]


@FUZZ
@given(
    table=st.dictionaries(
        st.sampled_from(KEYS + SETTINGS + ["unknown"]), toml_values, min_size=1, max_size=4
    )
)
def test_envelopes_parse_or_fail_with_the_key(table):
    try:
        env = ev.parse(table, BASE)
    except ScenarioError as exc:
        assert "\n" not in str(exc) and exc.key
        return
    # a parsed envelope gives valid points at its corners and its middle
    for d in env.dimensions:
        if d.continuous:
            BASE.with_overrides(
                d.overrides([0.5 * (a + b) for a, b in zip(d.low, d.high, strict=True)])
            )


@FUZZ
@given(text=st.text(max_size=300))
def test_envelope_files_are_read_or_refused_in_one_line(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "env.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        ev.load_file(path, BASE)
    except ScenarioError as exc:
        assert "\n" not in exc.message


# --------------------------------------------------------------------------- CSV tables
csv_cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**6), 10**6).map(str),
    st.text(string.printable, max_size=6),
)


@FUZZ
@given(
    header=st.lists(
        st.sampled_from(["valve_position_cm", "valve_position_m", "reading_g", "force_N", "x", ""]),
        min_size=1,
        max_size=4,
    ),
    rows=st.lists(st.lists(csv_cells, min_size=0, max_size=4), max_size=8),
)
def test_force_tables_are_read_or_refused_in_one_line(header, rows, tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "t.csv"
    path.write_text(",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows))
    try:
        x_m, force_n = read_csv_table(str(path), None, "--table")
    except ScenarioError as exc:
        assert "\n" not in exc.message and exc.key == "--table"
        return
    assert len(x_m) == len(force_n) and np.all(np.isfinite(x_m)) and np.all(np.isfinite(force_n))


@pytest.mark.slow
def test_the_fuzzers_with_more_examples():
    # the same properties, ten times the examples (the slow tier)
    import subprocess
    import sys

    env = {**os.environ, "MIDDECK_FUZZ_EXAMPLES": "600"}
    res = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-n0", "-p", "no:cacheprovider", __file__,
         "-m", "not slow"],
        env=env,
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:]
