"""Hostile input on the newer surfaces (issue 22): each kind, not one example of it.

Every case is a command line that must give exactly one ``error:`` line naming the option or key
(and, where it matters, what is allowed), exit code 2, no traceback, and leave every file as it
was: nothing created, nothing replaced, no hang on a special file.
"""

import json
import os
from pathlib import Path

import pytest

from middeck import cli

ROOT = Path(__file__).resolve().parents[1]
AIR = ROOT / "examples" / "dice-air-system.toml"


def _snapshot(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        out[str(p.relative_to(folder))] = (
            st.st_mode,
            p.read_bytes() if p.is_file() and not p.is_symlink() else None,
        )
    return out


def _rejected(argv, tmp_path, capsys, key, says=None):
    before = _snapshot(tmp_path)
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (argv, err)
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}"), (argv, err)
    assert "Traceback" not in err and out == ""
    if says:
        assert says in lines[0], lines[0]
    assert _snapshot(tmp_path) == before, f"{argv} changed the folder"
    return lines[0]


# --------------------------------------------------------------------------- single-file writers
def _foreign(folder: Path) -> Path:
    p = folder / "notes.txt"
    p.write_text("my notes\n")
    return p


def _fifo(folder: Path) -> Path:
    p = folder / "pipe.json"
    os.mkfifo(p)
    return p


def _json_list(folder: Path) -> Path:
    p = folder / "list.json"
    p.write_text("[1, 2, 3]\n")
    return p


def _a_folder(folder: Path) -> Path:
    p = folder / "out.json"
    p.mkdir()
    (p / "keep.txt").write_text("keep")
    return p


def _symlink(folder: Path) -> Path:
    target = folder / "target.json"
    target.write_text('{"machine": {}, "middeck": "0"}')
    p = folder / "link.json"
    p.symlink_to(target)
    return p


TARGETS = {
    "a file middeck did not write": (_foreign, "was not written by middeck"),
    "a FIFO": (_fifo, "not a regular file"),
    "a JSON list": (_json_list, "was not written by middeck"),
    "a folder": (_a_folder, "is a folder"),
    "a symbolic link": (_symlink, "symbolic link"),
}


@pytest.mark.parametrize("target", list(TARGETS))
def test_bench_out_replaces_only_its_own_results(target, tmp_path, capsys):
    make, says = TARGETS[target]
    path = make(tmp_path)
    _rejected(["bench", "--only", "B2", "--quick", "--out", path], tmp_path, capsys, "--out", says)


@pytest.mark.parametrize("target", list(TARGETS))
def test_fit_air_system_toml_replaces_only_its_own_output(target, tmp_path, capsys):
    make, says = TARGETS[target]
    path = make(tmp_path)
    argv = ["fit-air-system", "--toml", path, "--force"]
    _rejected(argv, tmp_path, capsys, "--toml", says)


def test_a_second_writer_of_one_file_is_refused_while_the_first_holds_it(tmp_path):
    # the lock: a writer holds it from before its check until its file is in place
    from middeck.io.outfile import OutputFile, OutputFileError

    target = tmp_path / "r.json"
    with OutputFile(target, "results", lambda p: True) as first:
        first.path.write_text("{}")
        with pytest.raises(OutputFileError, match="another middeck command is writing"):
            with OutputFile(target, "results", lambda p: True):
                pass
    assert target.read_text() == "{}"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no lock, no temporary left


def test_a_killed_writers_temporary_is_removed_by_the_next(tmp_path):
    from middeck.io.outfile import OutputFile

    target = tmp_path / "r.json"
    out = OutputFile(target, "results", lambda p: True)
    stale = tmp_path / (out._sibling("tmp") + "-abc123")
    stale.write_text("half")
    with out as o:
        o.path.write_text("{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_bench_updates_its_own_results_file(tmp_path):
    # the guard does not stop the benchmarks from updating their own file (checked only: no
    # benchmark runs here)
    from benchmarks.__main__ import is_results, parse

    own = tmp_path / "bench.json"
    own.write_text(json.dumps({"format": "middeck benchmarks", "B2": {}}))
    assert is_results(own) and parse(["--only", "B2", "--out", str(own)]).output.exists
    assert is_results(ROOT / "benchmarks" / "results.json")  # written before the format entry


# --------------------------------------------------------------------------- --set values
@pytest.mark.parametrize(
    "value, says",
    [
        ("3" * 5000, "more than 4300 digits"),
        ("[" * 3000 + "]" * 3000, "nested more than 32 deep"),
        ("[" * 40 + "]" * 40, "nested more than 32 deep"),
        ("{a = " * 40 + "1" + "}" * 40, "nested more than 32 deep"),
    ],
    ids=["5000_digits", "3000_deep", "40_deep", "40_deep_tables"],
)
def test_set_values_that_cannot_be_numbers_are_one_line(value, says, tmp_path, capsys):
    argv = ["run", "--preset", "dice-shuttle-1997", "--set", f"orbit.altitude_km={value}"]
    _rejected(argv + ["--out", tmp_path / "o"], tmp_path, capsys, "orbit.altitude_km", says)


# --------------------------------------------------------------------------- envelope files
def _envelope(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "env.toml"
    p.write_text(text)
    return p


ENVELOPES = {
    "an integer of 5000 digits": (
        f'"orbit.altitude_km" = [{"1" * 5000}]\n',
        "--envelope",
        "more than 4300 digits",
    ),
    "arrays 40 deep": ('"orbit.altitude_km" = ' + "[" * 40 + "]" * 40 + "\n", "--envelope", "32"),
    "a step outside the cabin": (
        'step = "x=5"\n"orbit.altitude_km" = [300.0]\n',
        "envelope.step",
        "outside the cabin box",
    ),
    "a step that is not one": (
        'step = "x=far"\n"orbit.altitude_km" = [300.0]\n',
        "envelope.step",
        "such as x=0.5",
    ),
    "an index beyond the list": (
        '"thrusters.units[9].force_scale" = {low = 0.9, high = 1.1}\n',
        'envelope."thrusters.units[9].force_scale"',
        "out of range",
    ),
    "a key that is not one": (
        '"orbit.altitud_km" = [300.0]\n',
        'envelope."orbit.altitud_km"',
        "did you mean 'orbit.altitude_km'",
    ),
}


@pytest.mark.parametrize("case", list(ENVELOPES))
def test_envelope_files_are_parsed_and_checked_like_scenarios(case, tmp_path, capsys):
    text, key, says = ENVELOPES[case]
    env = _envelope(tmp_path, text)
    argv = ["verify", "--preset", "dice-shuttle-1997", "--envelope", env, "--workers", "1"]
    line = _rejected(argv + ["--out", tmp_path / "v"], tmp_path, capsys, key, says)
    assert "internal error" not in line


def test_envelope_varies_list_indexed_keys_and_the_clock(dice):
    # what cannot be varied per run is grouped or refused, never an internal error: a list
    # index (one thruster's force scale) and the step (runs of one block share a clock)
    import middeck

    env = {
        "seeds": 1,
        "confirm": 1,
        "step": "",
        "thrusters.units[0].force_scale": {"low": 0.5, "high": 1.0},
        "simulation.dt_s": [0.1, 0.05],
    }
    res = middeck.verify(dice, env, workers=1)
    assert not res.fault
    fx = {r.key: r for r in res.requirements}["margin_force_x"]
    assert fx.point.get("thrusters.units[0].force_scale") is not None


# --------------------------------------------------------------------------- --compare, base
def _bad_envelope_file(tmp_path: Path) -> Path:
    p = tmp_path / "badenv.toml"
    p.write_text(
        'extends = "dice-shuttle-1997"\n[envelope]\n"orbit.altitude_km" = {low = 100, high = 300}\n'
    )
    return p


def test_report_compare_is_checked_as_check_checks_it(tmp_path, capsys):
    bad = _bad_envelope_file(tmp_path)
    base = ["report", "--preset", "dice-shuttle-1997", "--out", tmp_path / "r", "--compare"]
    _rejected(base + [bad], tmp_path, capsys, "--compare", "orbit.altitude_km")
    _rejected(base + [""], tmp_path, capsys, "--compare", "empty name")
    (tmp_path / "iss").mkdir()
    line = _rejected(base + [tmp_path / "iss"], tmp_path, capsys, "--compare", "is a folder")
    assert "iss-freeflyer" in line  # the preset the user probably meant
    line = _rejected(base + ["iss"], tmp_path, capsys, "--compare")
    assert "iss-freeflyer" in line
    assert cli.main(["check", str(bad)]) == 2  # check refuses the same file
    capsys.readouterr()


def test_a_sweep_whose_base_has_a_bad_envelope_is_refused(tmp_path, capsys):
    _bad_envelope_file(tmp_path)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "badenv.toml"\nruns = 2\n')
    _rejected(["sweep", sweep, "--out", tmp_path / "s.zarr"], tmp_path, capsys, "base")
    _rejected(["check", sweep], tmp_path, capsys, "base")


# --------------------------------------------------------------------------- tables
def test_fit_air_system_table_is_held_to_the_scenarios_bounds(tmp_path, capsys):
    t = tmp_path / "tiny.csv"
    t.write_text("valve_position_cm,force_N\n0,0.01\n0.0000001,0.005\n0.0000002,0.0\n")
    _rejected(["fit-air-system", "--table", t], tmp_path, capsys, "--table", "0.001 cm")
    t.write_text("valve_position_m,force_N\n0,0.01\n1e-300,0.005\n2e-300,0.0\n")
    _rejected(["fit-air-system", "--table", t], tmp_path, capsys, "--table")
    t.write_text("valve_position_cm,force_N\n0,5000\n2.5,2500\n5,0\n")
    _rejected(["fit-air-system", "--table", t], tmp_path, capsys, "--table", "1000")
