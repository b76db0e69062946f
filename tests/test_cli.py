"""The command line: presets, show, check and survey."""

import json
import subprocess
import sys

import pytest
import xarray as xr

from middeck import cli


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_presets_one_per_line(capsys):
    code, out, _ = run(capsys, "presets")
    assert code == 0 and out.splitlines()[0] == "dice-shuttle-1997"


def test_show_output_passes_check(capsys, tmp_path):
    code, out, _ = run(capsys, "show", "dice-shuttle-1997")
    p = tmp_path / "dice.toml"
    p.write_text(out)
    code, out, err = run(capsys, "check", str(p))
    assert (code, out.strip(), err) == (0, "ok", "")


BAD = [
    ("orbit.altitude_km=119", "orbit.altitude_km"),
    ("host.attitude.earth_surface=2", "host.attitude.earth_surface"),
    ("host.mass_kg=-1", "host.mass_kg"),
    ("host.inertia_kg_m2=[1.0, 0.0, 1.0]", "host.inertia_kg_m2"),
    ('disturbances.air_jets.fans_on=["F12"]', "disturbances.air_jets.fans_on[0]"),
    ("orbit.nonsense=1", "orbit.nonsense"),
    ('orbit.altitude_km="high"', "orbit.altitude_km"),
]


@pytest.mark.parametrize("override, key", BAD)
@pytest.mark.parametrize("command", ["check", "survey"])
def test_bad_input_one_line_exit_2_nothing_written(capsys, tmp_path, command, override, key):
    out_dir = tmp_path / "out"
    argv = [command, "--preset", "dice-shuttle-1997", "--set", override]
    if command == "survey":
        argv += ["--out", str(out_dir)]
    code, out, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}:"), err
    assert "Traceback" not in err
    assert not out_dir.exists()


def test_usage_errors_are_one_line(capsys):
    code, _, err = run(capsys, "check")
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "survey", "--preset", "dice-shuttle-1997")  # no --out
    assert code == 2 and err.startswith("error:") and "--out" in err
    code, _, err = run(capsys, "show", "no-such-preset")
    assert code == 2 and "did you mean" not in err or "allowed" in err


def test_survey_writes_results(capsys, tmp_path):
    out = tmp_path / "s"
    code, text, err = run(
        capsys,
        "survey",
        "--preset",
        "dice-shuttle-1997",
        "--out",
        str(out),
        "--duration",
        "60",
        "--set",
        'disturbances.air_jets.fans_on=["F5"]',
    )
    assert code == 0, err
    assert "peak |F| [N]" in text
    # the first line says what the survey did: the preset drifts open loop from home
    first = text.splitlines()[0]
    assert first.startswith("survey of ") and "drifting open loop" in first
    ds = xr.open_dataset(out / "survey.nc")
    assert ds.sizes["time"] == 61 and list(ds.axis.values) == ["x", "y", "z"]
    assert "force_air_jets" in ds and "host_torque_gravity_gradient" in ds
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["peak_force_N"]) >= {"drag", "srp", "air_jets", "total"}
    assert (out / "figures" / "air_jets.png").stat().st_size > 10_000
    ds.close()
    # a second run into the same folder needs --force
    code, _, err = run(capsys, "survey", "--preset", "dice-shuttle-1997", "--out", str(out))
    assert code == 2 and "--force" in err
    code, text, _ = run(
        capsys,
        "survey",
        "--preset",
        "dice-shuttle-1997",
        "--out",
        str(out),
        "--duration",
        "30",
        "--force",
        "--set",
        "survey.trajectory=home",
    )
    assert code == 0 and "held at home" in text.splitlines()[0]


@pytest.mark.slow  # moved to the slow tier: the everyday one stays within its budget
def test_thesis_survey_writes_the_figure_set(capsys, tmp_path):
    code, text, err = run(capsys, "survey", "--thesis", "--out", str(tmp_path / "t"))
    assert code == 0, err
    figs = sorted(p.name for p in (tmp_path / "t" / "figures").glob("*.png"))
    assert len(figs) == 16 and figs[0].startswith("fig3_03_drag_200km")
    summary = json.loads((tmp_path / "t" / "thesis_summary.json").read_text())
    assert summary["drag_200km"]["peak_force_N"] > summary["drag_450km"]["peak_force_N"]


def test_real_process_has_no_traceback(tmp_path):
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "middeck.cli",
            "check",
            "--preset",
            "dice-shuttle-1997",
            "--set",
            "orbit.altitude_km=50",
        ],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert p.stderr.strip() == "error: orbit.altitude_km: must be greater than 119 (got 50)"
