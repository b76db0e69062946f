"""The ``middeck`` command line.

Every command that takes a scenario accepts ``FILE`` or ``--preset NAME`` and repeatable
``--set key.path=value`` overrides. Bad input gives one ``error:`` line on stderr and exit code 2,
before anything is written (``middeck check`` lists every problem, one ``error:`` line each).
Output folders are written as a whole through :class:`middeck.io.outdir.OutputFolder`: complete or
absent, locked while written, and ``--force`` replaces only middeck's own output.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

EXIT_OK, EXIT_REQUIREMENT, EXIT_USAGE, EXIT_FAULT, EXIT_INTERNAL = 0, 1, 2, 3, 4
"""0 done (every requirement passed, for verify and --strict), 1 a requirement failed, 2 bad
input, 3 a numerical fault in a run, 4 an internal error (a bug: please report it)."""


class UsageError(Exception):
    """Bad command-line input: reported as one ``error:`` line with exit code 2."""


class RequirementFailed(Exception):
    """A requirement (or a benchmark's target) was not met: one ``error:`` line, exit code 1."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def _scenario_args(p: argparse.ArgumentParser, file_required: bool = False) -> None:
    p.add_argument("file", nargs="?", metavar="FILE", help="scenario TOML file")
    p.add_argument("--preset", metavar="NAME", help="built-in preset instead of FILE")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key with a TOML value, e.g. --set orbit.altitude_km=300",
    )


def _out_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (written whole)")
    p.add_argument(
        "--force", action="store_true", help="replace middeck output already in DIR (only that)"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="middeck", description="Free-flyer stationkeeping in a crewed cabin.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    sub.add_parser("presets", help="list the built-in presets")
    p = sub.add_parser("show", help="print a preset as TOML")
    p.add_argument("name", metavar="NAME")

    p = sub.add_parser("check", help="validate a scenario: prints ok or one line per problem")
    _scenario_args(p)

    p = sub.add_parser("survey", help="open-loop disturbance survey (thesis chapter 3)")
    _scenario_args(p)
    _out_args(p)
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="survey length [s] (default: the scenario's survey.duration_s)",
    )
    p.add_argument(
        "--dt", type=float, metavar="S", help="step [s] (default: the scenario's survey.dt_s)"
    )
    p.add_argument(
        "--thesis",
        action="store_true",
        help="run every thesis case and write the thesis's figure set",
    )

    p = sub.add_parser("run", help="closed-loop 6-DOF stationkeeping run")
    _scenario_args(p)
    _out_args(p)
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="run length [s] (default: the scenario's simulation.duration_s)",
    )
    p.add_argument(
        "--dt",
        type=float,
        metavar="S",
        help="integration step [s] (default: the scenario's simulation.dt_s)",
    )
    p.add_argument(
        "--seed", type=int, metavar="N", help="noise seed (default: the scenario's simulation.seed)"
    )
    p.add_argument(
        "--step",
        metavar="AXIS=METRES",
        help="step the position reference, e.g. x=0.5 (default: none, a hold at home)",
    )
    p.add_argument("--strict", action="store_true", help="exit 1 when a requirement fails")

    p = sub.add_parser(
        "verify", help="the worst case of every requirement over the operating envelope"
    )
    _scenario_args(p)
    p.add_argument(
        "--envelope", metavar="FILE", help="the envelope (default: the scenario's [envelope])"
    )
    p.add_argument("--out", metavar="DIR", help="write verify.json and candidates.nc into DIR")
    p.add_argument("--force", action="store_true", help="overwrite a verify result in DIR")
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="confirmation runs on N local Dask workers (default 2; 1 runs in this process)",
    )
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running Dask cluster")
    p.add_argument("--quiet", action="store_true", help="no progress lines")

    p = sub.add_parser(
        "design",
        help="the cheapest design that passes the envelope, or the region fixed hardware passes",
    )
    _scenario_args(p)
    p.add_argument("--design", metavar="FILE", help="the design table (default: [design])")
    p.add_argument(
        "--envelope", metavar="FILE", help="the envelope (default: the scenario's [envelope])"
    )
    p.add_argument(
        "--region",
        action="store_true",
        help="map where the present design passes (default when there is no [design])",
    )
    p.add_argument("--out", metavar="DIR", help="write design.json, design.toml and candidates")
    p.add_argument("--force", action="store_true", help="overwrite a design result in DIR")
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="confirmation runs on N local Dask workers (default 1: in this process)",
    )
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running Dask cluster")
    p.add_argument("--no-confirm", action="store_true", help="screened only: no closed loop")
    p.add_argument("--quiet", action="store_true", help="no progress lines")

    p = sub.add_parser("report", help="the design report: a self-contained HTML page")
    _scenario_args(p)
    _out_args(p)
    p.add_argument("--sweep", metavar="STORE.zarr", help="add a sweep's distributions")
    p.add_argument("--compare", metavar="PRESET|FILE", help="a second design, side by side")
    p.add_argument(
        "--step", default="x=0.5", metavar="AXIS=METRES", help="the step manoeuvre (default: x=0.5)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--strict", action="store_true", help="exit 1 when the verdict fails")
    p.add_argument(
        "--no-envelope",
        action="store_true",
        help="judge the scenario as given, without searching its [envelope]",
    )

    p = sub.add_parser("sweep", help="Monte Carlo sweep on Dask into a Zarr store")
    p.add_argument("sweep_file", nargs="?", metavar="SWEEP.toml", help="the sweep file")
    p.add_argument("--out", metavar="STORE.zarr", help="the Zarr store to write")
    p.add_argument(
        "--workers", type=int, metavar="N", help="local Dask workers (default: 2, one per core)"
    )
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running Dask cluster")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    p.add_argument("--force", action="store_true", help="replace an existing sweep store")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--summary", metavar="STORE.zarr", help="summarise a store and exit")

    p = sub.add_parser("bench", help="run the benchmarks (a source checkout's benchmarks/)")
    p.add_argument(
        "--only", default=None, help="comma-separated subset, e.g. B1,B2 (default: all of them)"
    )
    p.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    p.add_argument(
        "--out",
        default="bench-results.json",
        metavar="FILE",
        help="where to write the results (default: bench-results.json in the current folder)",
    )
    p.add_argument("--check", action="store_true", help="exit 1 when a benchmark misses its target")

    sub.add_parser("warmup", help="compile the kernels ahead, so that the first run starts at once")

    p = sub.add_parser("fit-thruster", help="fit a measured force table (CSV)")
    p.add_argument("csv", metavar="CSV", help="valve_position_cm (or _m), reading_g (or force_N)")

    # airflow (issue 15): velocity fields from CFD or measurements; logic in middeck.airflow
    p = sub.add_parser("airflow", help="cabin air velocity fields: import a CFD export, show one")
    a = p.add_subparsers(dest="airflow_command", parser_class=_Parser, metavar="ACTION")
    q = a.add_parser("import", help="grid scattered samples (PCD, x y z vx vy vz text, CSV)")
    q.add_argument("inputs", nargs="+", metavar="FILE", help="one file per time step, or folders")
    q.add_argument("--out", required=True, metavar="FIELD.nc", help="the NetCDF field to write")
    q.add_argument(
        "--force", action="store_true", help="replace FIELD.nc if middeck wrote it (only then)"
    )
    q.add_argument("--spacing", type=float, metavar="M", help="grid spacing [m]")
    q.add_argument("--dt", type=float, metavar="S", help="time between files [s]")
    q.add_argument("--t0", type=float, default=0.0, metavar="S", help="first time [s]")
    q.add_argument("--time-from-name", choices=("s", "ms"), help="time is the file name's number")
    q.add_argument("--method", default="linear", choices=("linear", "nearest", "rbf"))
    q.add_argument("--fill", default="nearest", choices=("nearest", "zero"), help="off the hull")
    q.add_argument("--holdout", type=float, default=0.05, metavar="SHARE", help="held-out share")
    q.add_argument("--length-unit", default="m", choices=("m", "cm", "mm", "in", "ft"))
    q.add_argument("--speed-unit", default="m/s", choices=("m/s", "cm/s", "mm/s", "ft/min", "ft/s"))
    q.add_argument("--seed", type=int, default=0, metavar="N", help="held-out draw")
    q.add_argument("--quiet", action="store_true", help="no progress lines")
    q = a.add_parser("show", help="extent, spacing, time span and speed statistics of a field")
    q.add_argument("field", metavar="FIELD", help="a NetCDF or Zarr field")

    p = sub.add_parser(
        "fit-air-system", help="calibrate the DICE fan-plenum-nozzle model to the Bus Mock-up"
    )
    p.add_argument("--table", metavar="CSV", help="nozzle A's force table instead of Table D.10")
    p.add_argument("--toml", metavar="FILE", help="write the calibrated [thrusters.air_system]")
    p.add_argument("--force", action="store_true", help="overwrite FILE")
    return parser


# --------------------------------------------------------------------------- helpers
def load_from_args(args):
    """The scenario named by FILE or --preset, with --set overrides applied."""
    from .scenario import load_scenario, parse_set, preset

    overrides = dict(parse_set(s) for s in args.overrides)
    if args.file is not None and not args.file.strip():
        raise UsageError("FILE: must name a scenario file (got an empty name)")
    if (args.file is None) == (args.preset is None):
        raise UsageError("give a scenario FILE or --preset NAME (exactly one)")
    if args.preset is not None:
        scenario = preset(args.preset, overrides)
    else:
        scenario = load_scenario(args.file, overrides)
    return checked(scenario)  # as `check` checks it, for every command


def checked(scenario, key: str = ""):
    """The scenario, checked as ``middeck check`` checks one: its tuning and geometry, its air
    field's file and its envelope (every dimension at its corners). ``key`` prefixes the
    message's key for a scenario named by an option (``--compare``) or a sweep's ``base``."""
    from . import params
    from .scenario.errors import ScenarioError

    try:
        params.loop_params(scenario)  # tuning and geometry errors surface before anything runs
        params.check_air_field(scenario)
        if scenario.envelope is not None:
            from .verification import envelope as ev

            ev.of_scenario(scenario)
        if scenario.design is not None:
            from .synthesis import spec as design_spec

            design_spec.of_scenario(scenario)  # every variable at its bounds
    except ScenarioError as exc:
        if not key:
            raise
        raise ScenarioError(key, f"{exc.key}: {exc.message}") from None
    return scenario


def _with_options(scenario, section: str, **values):
    """The scenario with the command-line options given (not None) set in ``section``."""
    given = {f"{section}.{k}": v for k, v in values.items() if v is not None}
    return scenario.with_overrides(given) if given else scenario


def _is_sweep_file(path: str | None) -> bool:
    """True for a sweep file (a top-level ``base`` key); read errors are left to the loader."""
    from .io.read import ReadError, read_text
    from .scenario.loader import ScenarioError, _parse_toml

    if not path:
        return False
    try:
        return "base" in _parse_toml(read_text(path), str(path))
    except (ReadError, ScenarioError):
        return False


def _output(args, kind: str):
    """The output folder of a command (checked now; locked and written on entering)."""
    from .io.outdir import OutputFolder

    return OutputFolder(args.out, kind, force=args.force)


def _check_step_target(scenario, step) -> None:
    from .scenario.loader import check_step

    check_step(scenario, step)


def _check_scheduler(address: str) -> None:
    """Refuse a ``--scheduler`` address nothing listens at, before anything is written."""
    import socket
    from urllib.parse import urlsplit

    if not address.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise UsageError(f"--scheduler: expected tcp://HOST:PORT (got {address!r})")
    if address.startswith("inproc://"):
        return
    try:
        parts = urlsplit(address)
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise UsageError(f"--scheduler: expected tcp://HOST:PORT (got {address!r})")
    try:
        socket.create_connection((host, port), timeout=10).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UsageError(f"--scheduler: nothing answers at {address} ({reason})") from None


def _positive(value, name):
    if value is not None and not (value > 0 and value < float("inf")):
        raise UsageError(f"{name}: must be a positive number (got {value})")


def _say(*parts):
    print(*parts, flush=True)


def _note_compiling() -> None:
    """Say on stderr that the kernels compile first, when numba's cache does not hold them."""
    from .warmup import COMPILING_NOTE, compiled_ahead

    if not compiled_ahead():
        print(f"note: {COMPILING_NOTE}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- commands
def cmd_presets(args):
    from .scenario import list_presets

    for name in list_presets():
        _say(name)


def cmd_show(args):
    from .scenario import preset

    sys.stdout.write(preset(args.name).to_toml())


def cmd_check(args):
    if args.preset is None and _is_sweep_file(args.file):
        if args.overrides:
            raise UsageError("--set applies to scenarios, not to sweep files")
        from .sweep.spec import check_store_size, load_sweep

        spec, base, _ = load_sweep(args.file)
        _check_sweep_base(base)
        check_store_size(spec, base, Path("store.zarr"))
    else:
        load_from_args(args)  # with its envelope: every dimension at its corners
    _say("ok")


SURVEY_WORDS = {
    "drift": "drifting open loop from home (no control; survey.trajectory = drift)",
    "home": "held at home (the free-flyer at rest at its home point; survey.trajectory = home)",
}
"""What a survey's trajectory does, in the first line of its output."""


def cmd_survey(args):
    _positive(args.duration, "--duration")
    _positive(args.dt, "--dt")
    if args.thesis:
        if args.file or args.preset or args.overrides:
            raise UsageError(
                "--thesis runs the thesis's own cases; give no FILE, --preset or --set"
            )
        with _output(args, "survey") as out:
            _thesis_survey(out.path, Path(args.out))
        return
    scenario = _with_options(load_from_args(args), "survey", duration_s=args.duration, dt_s=args.dt)
    from . import params

    sv = scenario.survey
    params.air_field_params(scenario, round(sv.duration_s / sv.dt_s) * sv.dt_s)  # read, checked

    from .io.atomic import write_json, write_netcdf
    from .plots.survey import write_survey_figures
    from .sim.summary import peak_table, survey_summary
    from .sim.survey import survey

    shown = Path(args.out)
    with _output(args, "survey") as out:
        _note_compiling()
        ds = survey(scenario)
        summary = survey_summary(ds)
        write_netcdf(out.path / "survey.nc", ds)
        write_json(out.path / "summary.json", summary)
        figs = write_survey_figures(ds, out.path / "figures")
    _say(
        peak_table(
            summary,
            f"survey of {scenario.name}, {SURVEY_WORDS[summary['trajectory']]}: "
            f"{summary['duration_s']:g} s at {summary['dt_s']:g} s",
        )
    )
    if summary["left_cabin_time_s"] is not None:
        _say(
            f"note: the free-flyer left the cabin box at t = {summary['left_cabin_time_s']:g} s "
            "while drifting; later values are outside the cabin"
        )
    outside = ds.attrs.get("air_field_outside_s", 0.0)
    if outside > 0:
        _say(
            f"note: the free-flyer was outside the air field for {outside:g} s, from t = "
            f"{ds.attrs['air_field_first_outside_s']:g} s"
        )
    _say(
        f"wrote {shown / 'survey.nc'}, {shown / 'summary.json'} and {len(figs)} figures in "
        f"{shown / 'figures'}"
    )


def _thesis_survey(out: Path, shown: Path):
    """Every thesis case into ``out`` (a temporary folder); messages name ``shown``."""
    from .io.atomic import save_figure, write_json, write_netcdf
    from .plots.survey import source_figure
    from .sim.summary import survey_peaks
    from .sim.survey import survey
    from .sim.thesis import CASES, ROUND_OFF, display_peak

    rows = []
    summary = {}
    header = f"{'fig':<5} {'case':<31} {'peak |F| [N]':>12} {'peak |T| [N m]':>14}  reference"
    _say(header)
    for case in CASES:
        ds = survey(case.scenario())
        peaks = survey_peaks(ds)
        cmp_ds = survey(case.scenario(case.compare)) if case.compare else None
        fig = source_figure(
            ds, case.source, f"Figure {case.figure}: {case.title}", cmp_ds, case.compare_label
        )
        chapter, num = case.figure.split(".")
        save_figure(out / "figures" / f"fig{chapter}_{int(num):02d}_{case.name}.png", fig)
        write_netcdf(out / "cases" / f"{case.name}.nc", ds)
        f, t = peaks["peak_force_N"][case.source], peaks["peak_torque_Nm"][case.source]
        entry = {
            "figure": case.figure,
            "title": case.title,
            "source": case.source,
            "peak_force_N": f,
            "peak_torque_Nm": t,
            "exact_zero": all(v is None or abs(v) < ROUND_OFF for v in (f, t)),
            "reference": case.thesis_says,
            "reference_source": case.says_source,
            "left_cabin_time_s": ds.attrs["left_cabin_time_s"],
        }
        if cmp_ds is not None:
            cp = survey_peaks(cmp_ds)
            entry[f"{case.compare_label}_peak_force_N"] = cp["peak_force_N"][case.source]
            entry[f"{case.compare_label}_peak_torque_Nm"] = cp["peak_torque_Nm"][case.source]
        summary[case.name] = entry
        line = (
            f"{case.figure:<5} {case.name:<31} {display_peak(f):>12} {display_peak(t):>14}  "
            f"{case.thesis_says} [{case.says_source}]"
        )
        rows.append(line)
        _say(line)
    write_json(out / "thesis_summary.json", summary)
    _say(
        f"wrote {len(CASES)} thesis figures to {shown / 'figures'} and the cases to "
        f"{shown / 'cases'}"
    )


def cmd_run(args):
    _positive(args.duration, "--duration")
    _positive(args.dt, "--dt")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: must be >= 0 (got {args.seed})")
    from .sim.run import parse_step

    try:
        step = parse_step(args.step)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    scenario = _with_options(
        load_from_args(args), "simulation", duration_s=args.duration, dt_s=args.dt, seed=args.seed
    )
    from . import params

    _check_step_target(scenario, step)
    params.loop_params(scenario, step)  # tuning errors surface before anything is written
    sim = scenario.simulation
    params.air_field_params(scenario, sim.steps * sim.dt_s)  # its block read and checked (cached)

    from .engine.flyer import FAULT_LEFT_FIELD, FAULT_NONFINITE
    from .io.atomic import write_json, write_netcdf
    from .plots.run import write_run_figures
    from .sim.batch import STATUS
    from .sim.run import simulate, summary_of, without_pid
    from .sim.survey import SimulationFault

    shown = Path(args.out)
    with _output(args, "run") as out:
        _note_compiling()
        ds = simulate(scenario, step=step, on_fault="truncate")
        summary = summary_of(ds)
        # a numerical fault, or a run that left the air field it was told to stop at (the
        # model no longer holds): exit 3 and nothing written, as for a survey
        code = {name: c for c, name in STATUS.items()}.get(summary.get("status"))
        if code in (FAULT_NONFINITE, FAULT_LEFT_FIELD):
            raise SimulationFault(summary["fault"], summary["fault_time_s"], None, code)
        companion = None
        bare_scenario = without_pid(scenario) if step else None
        if bare_scenario is not None:
            bare = simulate(bare_scenario, step=step, on_fault="truncate")
            companion = ("without PID (thesis T(s) alone)", bare)
        write_netcdf(out.path / "run.nc", ds)
        write_json(out.path / "summary.json", summary)
        figs = write_run_figures(ds, scenario, out.path / "figures", companion)
    _say(format_run_summary(summary, scenario))
    _say(
        f"wrote {shown / 'run.nc'}, {shown / 'summary.json'} and {len(figs)} figures in "
        f"{shown / 'figures'}"
    )
    return _strict(args, run_verdict(summary, scenario).ok)


def run_verdict(summary: dict, scenario):
    """The verdict of one run: its requirement checks, and the cabin box if it left it."""
    from .engine.flyer import FAULT_LEFT_CABIN, STATUS
    from .sim.requirements import Check, run_checks, verdict

    checks = run_checks(scenario, summary)
    if summary.get("status") == STATUS[FAULT_LEFT_CABIN]:
        checks.append(
            Check(
                "station_kept",
                f"stayed in the cabin box (left at {summary['fault_time_s']:g} s)",
                1.0,
                0.0,
                "<=",
            )
        )
    return verdict(checks)


def _strict(args, ok: bool) -> int:
    """Exit 1 for a failed requirement with --strict; 0 otherwise (the command did its job)."""
    return EXIT_REQUIREMENT if (getattr(args, "strict", False) and not ok) else EXIT_OK


def format_run_summary(s: dict, scenario=None) -> str:
    """A few lines: the requirement checks of a run (:mod:`middeck.sim.requirements`)."""
    from .engine.flyer import FAULT_LEFT_CABIN, STATUS
    from .sim.requirements import format_value

    lines = [
        f"run of {s['scenario']}: {s['duration_s']:g} s at {s['dt_s']:g} s, seed {s['seed']}"
        + (f", step {_step_words(s['step'])}" if s.get("step") else "")
    ]
    lines.append(
        f"  peak speed        {s['peak_speed_m_s']:.4f} m/s (limit {s['speed_limit_m_s']:.3f})"
    )
    lines.append(
        f"  position error    rms {s['rms_position_error_m'] * 1e3:.2f} mm, "
        f"max {s['max_position_error_m'] * 1e3:.2f} mm"
    )
    if s.get("settling_time_s") is not None or s.get("step"):
        st = s["settling_time_s"]
        lines.append(
            f"  settling          {'not settled' if st is None else f'{st:.1f} s'} "
            f"(within {s['settle_band_m'] * 100:g} cm), overshoot "
            f"{s['overshoot_m'] * 1e3:.1f} mm"
        )
    m = s["margin"]

    def axes(values):
        return "  ".join(
            f"{a} {format_value(float('inf') if v is None else v)}"
            for a, v in zip("xyz", values, strict=True)
        )

    lines.append(f"  authority margin  force {axes(m['force'])};  torque {axes(m['torque'])}")
    r = s["runaway"]
    lines.append(
        f"  runaway           {r['impact_energy_J']:.3f} J at {r['impact_speed_m_s']:.3f} "
        f"m/s (limit {r['limit_J']:g} J): {'ok' if r['ok'] else 'FAIL'}"
    )
    if s.get("wheels"):
        lines.extend(_wheel_lines(s["wheels"], axes))
    if s.get("status") == STATUS[FAULT_LEFT_CABIN]:
        lines.append(f"  station           NOT kept: {s['fault']}")
    if s.get("air_field_outside_s") is not None:
        lines.append(f"  air field         {s['air_field_outside_s']:g} s outside the field")
    if scenario is not None:
        lines.append("  " + run_verdict(s, scenario).headline())
    return "\n".join(lines)


def _wheel_lines(w: dict, axes) -> list[str]:
    """The reaction wheels' lines of a run summary: peak speed, dumping, margins, dump time."""
    i = max(range(len(w["names"])), key=lambda n: w["peak_speed_fraction"][n])
    times = [float("inf") if t is None else t for t in w["full_dump_time_s"]]
    k = max(range(len(times)), key=lambda n: times[n])
    slowest = "never" if times[k] == float("inf") else f"{times[k]:.3g} s"
    n = w["dump_events"]
    if w["management"] == "off":
        dumping, margins = "no dumping", "no dumping"
    else:
        dumping = (
            f"{w['management']} dumping {'once' if n == 1 else f'{n} times'}, "
            f"{100 * w['dump_fraction']:.0f} % of the time"
        )
        margins = axes(w["dumping_margin"])
    return [
        f"  wheels            {w['mode']}: peak {100 * w['peak_speed_fraction'][i]:.1f} % of "
        f"the speed limit ({w['names'][i]}); {dumping}",
        f"  dumping margin    {margins};  a full {w['names'][k]} empties in {slowest}",
    ]


def _step_words(step) -> str:
    """``{"x": 0.5}`` -> ``x=0.5`` (as given on the command line)."""
    if isinstance(step, dict):
        return ",".join(f"{k}={v:g}" for k, v in step.items())
    return str(step)


def cmd_sweep(args):
    if args.summary:
        if args.sweep_file or args.out:
            raise UsageError("--summary takes only the store: middeck sweep --summary STORE.zarr")
        from .sweep.summary import summary_text

        if not Path(args.summary).exists():
            raise UsageError(f"--summary: {args.summary} does not exist")
        try:
            _say(summary_text(args.summary))
        except (ValueError, KeyError) as exc:
            raise UsageError(f"--summary: {args.summary}: {exc}") from None
        return
    if not args.sweep_file or args.out is None:
        raise UsageError("give a sweep file and --out STORE.zarr (or --summary STORE.zarr)")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise UsageError(f"--workers: must be 1-256 (got {args.workers})")
    if args.workers is not None and args.scheduler:
        raise UsageError("--workers and --scheduler exclude each other")
    if args.resume and args.force:
        raise UsageError("--resume and --force exclude each other")
    from .io.outdir import OutputFolder
    from .sweep.spec import check_store_size, load_sweep

    spec, base, text = load_sweep(args.sweep_file)
    _check_sweep_base(base)
    folder = OutputFolder(args.out, "sweep", force=args.force, resume=args.resume)  # checks it
    check_store_size(spec, base, folder.target)
    if args.scheduler:
        _check_scheduler(args.scheduler)
    from .sweep.runner import run_sweep

    before = _runs_done(folder.target) if args.resume else 0
    _note_compiling()
    rep = run_sweep(
        spec,
        base,
        text,
        folder,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        quiet=args.quiet,
        force=args.force,
    )
    written = _runs_done(folder.target) - before
    done = f"; {rep['skipped_blocks']} already done" if rep["skipped_blocks"] else ""
    _say(
        f"sweep: {_plural(rep['written_blocks'], 'block')} ({_plural(written, 'run')}) written "
        f"to {args.out}{done}; {rep['runs']} runs in {_plural(rep['blocks'], 'block')} in all"
    )


def _check_sweep_base(base: dict) -> None:
    """A sweep's base is a scenario like any other: refused where ``check`` refuses it."""
    from .scenario.loader import validate

    checked(validate(base, "base"), "base")


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _runs_done(store: Path) -> int:
    """Runs written in a sweep store (0 for none or an unreadable one)."""
    import numpy as np

    try:
        import zarr

        return int((np.asarray(zarr.open_group(str(store), mode="r")["done"][:]) > 0).sum())
    except Exception:  # noqa: BLE001 - a missing or partial store has written nothing we count
        return 0


def cmd_bench(args):
    root = Path(__file__).resolve().parents[2]
    if not (root / "benchmarks" / "__main__.py").exists():
        raise UsageError(
            "benchmarks/ is not next to this middeck install; run `python -m "
            "benchmarks` from a source checkout"
        )
    sys.path.insert(0, str(root))
    from benchmarks.__main__ import main as bench_main
    from benchmarks.__main__ import parse

    argv = ["--out", os.path.abspath(args.out)]  # not resolved: a link is refused, not followed
    argv += (["--only", args.only] if args.only else []) + (["--quick"] if args.quick else [])
    argv += ["--check"] if args.check else []
    try:
        parse(argv)  # an unknown benchmark, a bad --out: one error line before anything runs
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    code = bench_main(argv)
    if code == 1:
        raise RequirementFailed("a benchmark missed its target (see the lines above)")
    if code != 0:
        raise UsageError("a benchmark failed")


def cmd_warmup(args):
    from .warmup import WARMUP_CASES, compiled_ahead, warmup

    if compiled_ahead():
        _say("the kernels are compiled already; nothing to do")
        return
    _say(f"compiling the kernels with short runs of {', '.join(WARMUP_CASES)} ...")
    took = warmup(progress=_say)
    _say(f"compiled and cached in {took:.0f} s; later runs start at once")


def _compare_scenario(name: str):
    """The scenario ``--compare`` names (a preset or a scenario file), checked as ``check``
    checks one; a name that is neither says which presets are near it."""
    import difflib

    from .io.read import ReadError, read_text
    from .scenario import list_presets, load_scenario, preset

    presets = list_presets()
    if not name.strip():
        raise UsageError(
            f"--compare: must name a preset ({', '.join(presets)}) or a scenario file "
            "(got an empty name)"
        )
    if name in presets:
        return checked(preset(name), "--compare")
    path = Path(name)
    near = (
        difflib.get_close_matches(name, presets, n=1, cutoff=0.3)
        or [p for p in presets if p.startswith(name)][:1]
    )
    hint = f"; did you mean the preset {near[0]!r}?" if near else ""
    if not path.is_file():
        what = "a folder" if path.is_dir() else "neither a preset nor a file"
        raise UsageError(
            f"--compare: {name!r} is {what}; give a preset ({', '.join(presets)}) or a scenario "
            f"file{hint}"
        )
    try:
        read_text(path, "scenario file")
    except ReadError as exc:
        raise UsageError(f"--compare: {name}: {exc}{hint}") from None
    return checked(load_scenario(path), "--compare")


def cmd_report(args):
    from .sim.run import parse_step

    try:
        step = parse_step(args.step)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    scenario = load_from_args(args)
    compare = None
    if args.compare is not None:
        compare = _compare_scenario(args.compare)
    if args.sweep:
        from .sweep.summary import load

        if not Path(args.sweep).exists():
            raise UsageError(f"--sweep: {args.sweep} does not exist")
        try:
            load(args.sweep)
        except (ValueError, KeyError, FileNotFoundError) as exc:
            raise UsageError(f"--sweep: {args.sweep}: {exc}") from None
    from . import params

    _check_step_target(scenario, step)
    params.loop_params(scenario, step)
    from .reporting.build import build_report

    with _output(args, "report") as out:
        _note_compiling()
        path = build_report(
            scenario,
            out.path,
            sweep=args.sweep,
            quiet=args.quiet,
            step=args.step,
            compare=compare,
            envelope=not args.no_envelope,
        )
        verdict = json.loads((out.path / "verdict.json").read_text(encoding="utf-8"))
    shown = Path(args.out)
    _say(verdict["headline"])
    _say(f"wrote {shown / path.name} and {shown / 'verdict.json'}")
    return _strict(args, verdict["ok"])


def _envelope_and_workers(args, scenario):
    """The envelope of ``verify`` and ``design`` (``--envelope`` or the scenario's), with their
    ``--workers`` and ``--scheduler`` checked first."""
    from .verification import EnvelopeError
    from .verification import envelope as ev

    if args.workers is not None and not 1 <= args.workers <= 256:
        raise UsageError(f"--workers: must be 1-256 (got {args.workers})")
    if args.workers is not None and args.scheduler:
        raise UsageError("--workers and --scheduler exclude each other")
    if args.scheduler:
        _check_scheduler(args.scheduler)
    env = ev.load_file(args.envelope, scenario) if args.envelope else ev.of_scenario(scenario)
    if env is None:
        raise EnvelopeError(
            "envelope", "the scenario has no [envelope]; add one or give --envelope FILE"
        )
    return env


def cmd_verify(args):
    from .verification import verify

    scenario = load_from_args(args)
    env = _envelope_and_workers(args, scenario)
    folder = _output(args, "verify") if args.out is not None else None  # checked before the search
    progress = (
        None if args.quiet else (lambda m: print(f"verify: {m}", file=sys.stderr, flush=True))
    )
    if folder is None:
        result = verify(
            scenario, env, workers=args.workers, scheduler=args.scheduler, progress=progress
        )
        _say(result.text())
        return result.exit_code
    from .io.atomic import write_json, write_netcdf

    with folder as out:  # locked while the search and the confirmation run
        result = verify(
            scenario, env, workers=args.workers, scheduler=args.scheduler, progress=progress
        )
        write_json(out.path / "verify.json", result.to_dict())
        write_netcdf(out.path / "candidates.nc", result.candidates)
    _say(result.text())
    shown = Path(args.out)
    _say(f"wrote {shown / 'verify.json'} and {shown / 'candidates.nc'}")
    return result.exit_code


def cmd_design(args):
    from .synthesis import design
    from .synthesis import spec as spec_mod

    scenario = load_from_args(args)
    env = _envelope_and_workers(args, scenario)
    problem = None
    if not args.region:
        if args.design:
            problem = spec_mod.load_file(args.design, scenario)
        else:
            problem = spec_mod.of_scenario(scenario)
    folder = _output(args, "design") if args.out is not None else None  # checked first
    progress = (
        None if args.quiet else (lambda m: print(f"design: {m}", file=sys.stderr, flush=True))
    )
    if problem is None:
        return _region(args, scenario, env, folder, progress)
    workers = 1 if args.workers is None and not args.scheduler else args.workers

    def run():
        return design(
            scenario,
            problem,
            env,
            workers=workers,
            scheduler=args.scheduler,
            progress=progress,
            confirm=not args.no_confirm,
        )

    if folder is None:
        result = run()
        _say("\n".join(result.text()))
        return result.exit_code
    from .io.atomic import write_json, write_text

    extends = args.file if args.file is not None else args.preset
    if args.file is not None:
        extends = str(Path(args.file).resolve())
    with folder as out:
        result = run()
        write_json(out.path / "design.json", result.to_dict())
        write_text(out.path / "design.toml", result.toml(extends))
        write_json(out.path / "candidates.json", [_candidate(j) for j in result.candidates])
    _say("\n".join(result.text()))
    shown = Path(args.out)
    _say(f"wrote {shown / 'design.json'}, {shown / 'design.toml'} and {shown / 'candidates.json'}")
    return result.exit_code


def _candidate(j) -> dict:
    import math

    return {
        "design": {k: (v if not hasattr(v, "item") else v.item()) for k, v in j.design.items()},
        "objective": j.objective if math.isfinite(j.objective) else None,
        "worst_slack": j.worst if math.isfinite(j.worst) else None,
        "error": j.error or None,
    }


def _region(args, scenario, env, folder, progress):
    from .synthesis.region import operating_region

    if folder is None:
        region = operating_region(scenario, env, progress=progress)
        _say("\n".join(region.text()))
        return region.exit_code
    from .io.atomic import write_json

    with folder as out:
        region = operating_region(scenario, env, progress=progress)
        write_json(out.path / "region.json", region.to_dict())
    _say("\n".join(region.text()))
    _say(f"wrote {Path(args.out) / 'region.json'}")
    return region.exit_code


def cmd_fit_thruster(args):
    from .core.thruster import ForceCurve
    from .scenario.loader import read_csv_table

    x_m, force_N = read_csv_table(args.csv, None, args.csv)
    try:
        curve = ForceCurve(x_m, force_N)
    except ValueError as exc:
        raise UsageError(f"{args.csv}: {exc}") from None
    f = curve.fit()
    _say(f"full-on net force   {f['full_on_N']:.4e} N")
    _say(f"mean net slope      {f['slope_N_per_cm']:.4e} N/cm")
    _say(f"net at neutral      {f['net_at_neutral_N']:.2e} N (neutral {f['neutral_m'] * 100:g} cm)")


def cmd_airflow(args):
    from .airflow import AirflowError, describe, import_points
    from .airflow.field import written_by_middeck

    try:
        if args.airflow_command == "show":
            _say(describe(args.field))
        elif args.airflow_command == "import":
            from .io.outfile import OutputFile

            if args.out.rstrip("/").lower().endswith(".zarr"):
                raise UsageError(
                    f"--out: {args.out}: airflow import writes NetCDF; name a .nc file (Zarr "
                    "stores are read, not written)"
                )
            # checked before any sample is read; written whole, under a lock, only over a field
            # middeck wrote (and only with --force)
            out = OutputFile(
                args.out, "an air field", written_by_middeck, force=args.force, option="--out"
            )
            report = import_points(
                args.inputs,
                out,
                spacing=args.spacing,
                dt=args.dt,
                t0=args.t0,
                time_from_name=args.time_from_name,
                method=args.method,
                fill=args.fill,
                holdout=args.holdout,
                length_unit=args.length_unit,
                speed_unit=args.speed_unit,
                seed=args.seed,
                progress=None  # progress on a terminal only: a script's stderr stays clean
                if args.quiet or not sys.stderr.isatty()
                else (lambda m: print(f"airflow import: {m}", file=sys.stderr, flush=True)),
            )
            for note in report.notes:
                print(f"note: {_one_line(note)}", file=sys.stderr)
            _say(report.text())
        else:
            raise UsageError("airflow: give an action, import or show")
    except AirflowError as exc:
        raise UsageError(str(exc)) from None


FIT_HEADER = "# written by middeck fit-air-system: the calibrated DICE air system\n"


def _starts_with(path: Path, header: str) -> bool:
    try:
        with open(path, encoding="utf-8") as f:
            return f.read(len(header)) == header
    except (OSError, UnicodeDecodeError):
        return False


def cmd_fit_air_system(args):
    from .core import air_calibration as ac

    x = g = None
    if args.table is not None:
        from .scenario.loader import check_force_table, read_csv_table

        x_m, force_N = read_csv_table(args.table, None, "--table")  # bounded read
        check_force_table(x_m, force_N, "--table")
        x, g = x_m, ac.reading_of(force_N)
    out = None
    if args.toml is not None:
        from .io.outfile import OutputFile

        out = OutputFile(
            args.toml,
            "a fitted air system",
            lambda p: _starts_with(p, FIT_HEADER),
            force=args.force,
            option="--toml",
        )
    cal = ac.fit_dice(x, g)
    state = "converged" if cal.success else "NOT converged"
    _say(f"DICE air system fitted to the Bus Mock-up ({state})")
    _say(f"{'unknown':22s} {'value':>11s} {'1 sigma':>10s}  pinned by")
    for name in ac.NAMES:
        pins = cal.pins[name]
        by = ", ".join(f"{lab} ({f:.0f}x)" for lab, f in pins[:2]) or "(weakly: all together)"
        _say(f"{name:22s} {cal.values[name]:11.4g} {cal.sigma[name]:10.2g}  {by}")
    _say(f"{'x [cm]':>7s} {'measured [g]':>13s} {'model [g]':>10s}")
    for xi, mi, gi in zip(cal.table_x_cm, cal.table_g, cal.model_g, strict=True):
        _say(f"{xi:7.2f} {mi:13.2f} {gi:10.3f}")
    err = ac.reading_of(ac.STATED_ERROR_N)
    _say(
        f"table residuals: RMS {cal.rms_g:.3f} g, max {cal.max_g:.3f} g; stated error "
        f"+-{err:.3f} g (+-{ac.STATED_ERROR_N:g} N): "
        f"{'within' if cal.max_g <= err else 'OUTSIDE'}"
    )
    _say(
        f"mean nozzle: empty bus {cal.empty_mean_g:.3f} g (Table D.7 {ac.EMPTY_MEAN_G:.3f} g), "
        f"full bus {cal.full_mean_g:.3f} g ({cal.full_mean_g / cal.empty_mean_g:.2f} of empty)"
    )
    _say(
        f"bus full at neutral: plenum {cal.plenum_pressure_Pa:.3g} Pa, flow "
        f"{cal.flow_m3_s * 1e3:.3g} L/s, fan air power {cal.air_power_W:.3g} W, fan at "
        f"{cal.operating_fraction:.2f} of free delivery; jet {cal.jet_speed_m_s:.3g} m/s fully "
        f"open (IPM: about 10 m/s)"
    )
    if out is not None:
        from .scenario.loader import dump_toml

        text = FIT_HEADER + dump_toml({"thrusters": {"air_system": ac.dice_section(cal)}})
        with out:
            out.path.write_text(text, encoding="utf-8")
        _say(f"wrote {args.toml}")


COMMANDS = {
    "presets": cmd_presets,
    "show": cmd_show,
    "check": cmd_check,
    "survey": cmd_survey,
    "run": cmd_run,
    "fit-thruster": cmd_fit_thruster,
    "verify": cmd_verify,
    "design": cmd_design,
    "fit-air-system": cmd_fit_air_system,
    "sweep": cmd_sweep,
    "report": cmd_report,
    "bench": cmd_bench,
    "airflow": cmd_airflow,
    "warmup": cmd_warmup,
}


def main(argv: list[str] | None = None) -> int:
    from .io.outdir import OutputError
    from .scenario import ScenarioError

    parser = build_parser()
    command = None
    try:
        args = parser.parse_args(argv)
        command = args.command
        if args.version:
            from ._version import __version__

            _say(f"middeck {__version__}")
            return EXIT_OK
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        return COMMANDS[args.command](args) or EXIT_OK
    except (UsageError, ScenarioError, OutputError) as exc:
        problems = getattr(exc, "problems", None)
        if command == "check" and problems:
            for key, message in problems:  # every problem, so all can be fixed at once
                print(f"error: {_one_line(f'{key}: {message}')}", file=sys.stderr)
        else:
            print(f"error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_USAGE
    except RequirementFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_REQUIREMENT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the last line of defence for the CLI
        from .sim.survey import SimulationFault

        if isinstance(exc, SimulationFault):
            print(f"error: {_one_line(str(exc))}", file=sys.stderr)
            return EXIT_FAULT
        if os.environ.get("MIDDECK_DEBUG"):
            raise
        print(
            f"error: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
            "(set MIDDECK_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def _one_line(text: str) -> str:
    """A message on one line: line breaks (e.g. from a user's key) become spaces."""
    return " ".join(text.splitlines())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
