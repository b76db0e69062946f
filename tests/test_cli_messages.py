"""What the command line says: help defaults, the run summary, compiling, warmup, bench."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from middeck import cli
from middeck import warmup as wu

ROOT = Path(__file__).resolve().parents[1]


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _help(capsys, command):
    with pytest.raises(SystemExit) as e:
        cli.main([command, "--help"])
    assert e.value.code == 0
    return " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize(
    "command, words",
    [
        (
            "survey",
            [
                "survey length [s] (default: the scenario's survey.duration_s)",
                "(default: the scenario's survey.dt_s)",
            ],
        ),
        (
            "run",
            [
                "(default: the scenario's simulation.duration_s)",
                "(default: the scenario's simulation.dt_s)",
                "noise seed (default: the scenario's simulation.seed)",
                "(default: none, a hold at home)",
            ],
        ),
        ("report", ["the step manoeuvre (default: x=0.5)"]),
        ("sweep", ["(default: 2, one per core)"]),
        (
            "bench",
            ["(default: bench-results.json in the current folder)", "(default: all of them)"],
        ),
    ],
)
def test_help_says_where_each_default_comes_from(capsys, command, words):
    text = _help(capsys, command)
    for w in words:
        assert w in text, w


def test_run_summary_labels_the_axes(capsys, tmp_path):
    code, out, err = run(
        capsys, "run", "--preset", "dice-shuttle-1997", "--duration", "30", "--out", str(tmp_path)
    )
    assert code == 0, err
    line = next(ln for ln in out.splitlines() if "authority margin" in ln)
    number = r"(> 1000|no disturbance|[0-9.e+-]+)"
    assert re.search(rf"force x {number}  y {number}  z {number};  torque x {number}", line), line
    assert "y > 1000" in line  # DICE's y margin is tens of thousands: not printed as 45602.82
    assert (tmp_path / "figures" / "cabin_top.png").exists()
    assert (tmp_path / "figures" / "cabin_side.png").exists()


@pytest.mark.slow  # moved to the slow tier: the everyday one stays within its budget
def test_first_run_says_it_compiles(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(wu, "compiled_ahead", lambda: False)
    code, _, err = run(
        capsys,
        "survey",
        "--preset",
        "dice-shuttle-1997",
        "--duration",
        "10",
        "--out",
        str(tmp_path),
    )
    assert code == 0
    assert "note: compiling the kernels (first run only" in err and "middeck warmup" in err
    monkeypatch.setattr(wu, "compiled_ahead", lambda: True)
    code, _, err = run(
        capsys,
        "survey",
        "--preset",
        "dice-shuttle-1997",
        "--duration",
        "10",
        "--out",
        str(tmp_path),
        "--force",
    )
    assert code == 0 and "compiling" not in err


def test_compiled_ahead_reads_numba_cache(tmp_path):
    # an empty numba cache: nothing compiled yet (a fresh process, so nothing in memory either)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    code = "from middeck.warmup import compiled_ahead; print(compiled_ahead())"
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "False"


def test_warmup_compiles_then_says_nothing_is_left(capsys):
    code, out, _ = run(capsys, "warmup")
    assert code == 0
    assert "compiled and cached in" in out or "compiled already" in out
    assert wu.compiled_ahead()
    code, out, _ = run(capsys, "warmup")
    assert (code, out.strip()) == (0, "the kernels are compiled already; nothing to do")


def test_warmup_shows_each_step_and_a_heartbeat():
    # a line as each of the four steps ends, and one every `every_s` while a step runs (the
    # first warmup in a fresh venv compiled for two minutes with nothing on the screen)
    lines = []
    wu.warmup(progress=lines.append, every_s=0.001)
    steps = [x for x in lines if x.strip()[:3] in ("1/4", "2/4", "3/4", "4/4")]
    assert [x.split()[0] for x in steps] == ["1/4", "2/4", "3/4", "4/4"], lines
    assert "survey of dice-shuttle-1997" in steps[0] and "closed loop of iss-freeflyer" in steps[3]
    assert any("still compiling the" in x for x in lines)  # the heartbeat names the step


def test_fit_thruster_example_csv(capsys):
    code, out, err = run(capsys, "fit-thruster", str(ROOT / "examples" / "thruster-force.csv"))
    assert code == 0, err
    # Table D.10: 1.9 g full on, g = 9.8 m/s^2, half the reading reflects (thesis section D)
    assert f"full-on net force   {1.9e-3 * 9.8 / 2:.4e} N" in out


@pytest.fixture
def fake_bench(monkeypatch):
    """B2 with a made-up timing, so the command's plumbing is tested without timing anything."""
    sys.path.insert(0, str(ROOT))
    import benchmarks.b2_single as b2

    def fake(repeats=3):
        return {"target_s": 0.1, "step": {"wall_s": 0.25}}

    monkeypatch.setattr(b2, "run", fake)
    yield
    sys.path.remove(str(ROOT))


def test_bench_rejects_an_unknown_benchmark_and_writes_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "bench", "--only", "B9")
    assert code == 2
    assert (
        err.strip() == "error: --only: unknown benchmark B9; choose from B1, B2, B3, B4, B5, B6, B7"
    )
    code, _, err = run(capsys, "bench", "--only", "B2", "--out", str(tmp_path))
    assert code == 2 and "is a folder" in err
    assert list(tmp_path.iterdir()) == []


def test_bench_writes_here_says_a_missed_target_and_check_exits_1(
    capsys, tmp_path, monkeypatch, fake_bench
):
    tracked = ROOT / "benchmarks" / "results.json"
    before = tracked.read_bytes()
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "bench", "--only", "B2")
    assert code == 0
    assert "TARGET MISSED: B2: 250 ms per 420 s run (target < 100 ms)" in out
    written = json.loads((tmp_path / "bench-results.json").read_text())
    assert written["B2"]["step"]["wall_s"] == 0.25
    assert tracked.read_bytes() == before  # the checkout's file is left alone
    code, _, err = run(capsys, "bench", "--only", "B2", "--check", "--out", "b.json")
    assert code == 1 and err.startswith("error: a benchmark missed its target")
    assert (tmp_path / "b.json").exists()


def test_bench_judges_each_target():
    sys.path.insert(0, str(ROOT))
    try:
        from benchmarks.__main__ import judge
    finally:
        sys.path.remove(str(ROOT))
    assert judge("B2", {"target_s": 0.1, "step": {"wall_s": 0.062}})[0] is True
    met, text = judge(
        "B3", {"target_us_per_run_step": 0.5, "step": {"two_workers_us_per_run_step": 3.9}}
    )
    assert met is False and "3.9 us/run-step" in text
    assert judge("B4", {"exponent_runs": 0.97, "exponent_steps": 0.94})[0] is True
    assert judge("B4", {"exponent_runs": 1.2, "exponent_steps": 0.94})[0] is False
    assert judge("B1", {"skipped": "no Basilisk"})[0] is None
    assert judge("B1", {"ratio": 33.6, "agree": True})[0] is True
    assert judge("B6", {"closed_loop": {"ratio_field_6_to_jets": 1.4, "target_ratio": 2.0}})[0]
    assert (
        judge("B6", {"closed_loop": {"ratio_field_6_to_jets": 2.4, "target_ratio": 2.0}})[0]
        is False
    )
