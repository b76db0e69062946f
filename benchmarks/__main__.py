"""Run the benchmarks: ``python -m benchmarks [--only B1,B2] [--quick] [--out FILE] [--check]``.

Results go to ``--out`` (default ``bench-results.json`` in the current folder; the checkout's
tracked ``benchmarks/results.json`` is updated only when named). Each benchmark's figure is
judged against its target (:func:`judge`); ``--check`` exits 1 when one misses it.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
from pathlib import Path

from .common import machine

BENCHMARKS = ("B1", "B2", "B3", "B4", "B5", "B6", "B7")
DEFAULT_OUT = "bench-results.json"


def parse(argv=None) -> argparse.Namespace:
    """The arguments, checked: ``--only`` names known benchmarks (ValueError otherwise)."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks")
    ap.add_argument("--only", default=",".join(BENCHMARKS), help="comma-separated subset")
    ap.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    ap.add_argument(
        "--out", default=DEFAULT_OUT, help=f"results file (default: {DEFAULT_OUT} in this folder)"
    )
    ap.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = ap.parse_args(argv)
    wanted = [x.strip().upper() for x in args.only.split(",") if x.strip()]
    bad = [w for w in wanted if w not in BENCHMARKS]
    if bad or not wanted:
        raise ValueError(
            f"--only: unknown benchmark {', '.join(bad) or repr(args.only)}; "
            f"choose from {', '.join(BENCHMARKS)}"
        )
    out = Path(args.out)
    if not out.resolve().parent.is_dir():
        raise ValueError(f"--out: the folder of {out} does not exist")
    from middeck.io.outfile import OutputFile, OutputFileError

    try:  # a folder, a FIFO or device, a file middeck did not write: refused before anything runs
        args.output = OutputFile(out, "benchmark results", is_results, replace_own=True)
    except OutputFileError as exc:
        raise ValueError(str(exc)) from None
    args.wanted = set(wanted)
    return args


FORMAT = "middeck benchmarks"
"""The ``format`` entry of a results file (files written before it carry ``machine`` and
``middeck`` instead)."""


def _read_results(path: Path) -> dict | None:
    """The results object of a middeck results file, or None if it is not one."""
    from middeck.io.read import ReadError, read_text

    try:
        data = json.loads(read_text(path, "results file"))
    except (ReadError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict):
        return None
    if data.get("format") == FORMAT or ("machine" in data and "middeck" in data):
        return data
    return None


def is_results(path: Path) -> bool:
    """True when ``path`` is a results file that the benchmarks wrote."""
    return _read_results(path) is not None


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def judge(name: str, r: dict) -> tuple[bool | None, str]:
    """(met, text) of one benchmark's result against its target; None: cannot be judged."""
    if name == "B1":
        if "skipped" in r:
            return None, "B1: not judged (Basilisk is not installed)"
        ok = bool(r.get("agree")) and (r.get("ratio") or 0) > 1.0
        return ok, f"B1: {r.get('ratio', 0):.1f}x Basilisk's speed, agree {r.get('agree')}"
    if name == "B2":
        # the first call for a scenario (set-up caches cold); older results have the repeat only
        first, repeat = _get(r, "step", "first_wall_s"), _get(r, "step", "wall_s")
        wall, target = (first if first is not None else repeat), r.get("target_s")
        if wall is None or target is None:
            return None, "B2: not judged (no timing)"
        text = f"B2: {wall * 1e3:.0f} ms per 420 s run"
        if first is not None and repeat is not None:
            text += f" (first call; {repeat * 1e3:.0f} ms repeated)"
        return wall < target, f"{text} (target < {target * 1e3:g} ms)"
    if name == "B3":
        us = _get(r, "step", "two_workers_us_per_run_step")
        target = r.get("target_us_per_run_step")
        if us is None or target is None:
            return None, "B3: not judged (no timing)"
        return us <= target, f"B3: {us:.2g} us/run-step on 2 workers (target <= {target:g})"
    if name == "B4":
        e = [r.get("exponent_runs"), r.get("exponent_steps")]
        if None in e:
            return None, "B4: not judged (no exponents)"
        ok = all(abs(x - 1.0) <= 0.1 for x in e)
        return ok, f"B4: exponents {e[0]:.2f} (runs), {e[1]:.2f} (steps) (target 1.0 +- 0.1)"
    if name == "B5":
        wall, target = r.get("wall_s"), r.get("target_s")
        if wall is None or target is None:
            return None, "B5: not judged (no timing)"
        return (
            wall < target,
            f"B5: verify on the DICE envelope in {wall:.0f} s (target < {target:g} s)",
        )
    if name == "B6":
        ratio, target = (
            _get(r, "closed_loop", "ratio_field_6_to_jets"),
            _get(r, "closed_loop", "target_ratio"),
        )
        if ratio is None or target is None:
            return None, "B6: not judged (no timing)"
        return (
            ratio <= target,
            f"B6: air field (6 points) {ratio:.2f}x the analytic jets (target <= {target:g}x)",
        )
    if name == "B7":
        wall = r.get("wall_s")
        if wall is None:
            return None, "B7: not judged (no timing)"
        target = r.get("target_s", 300.0)
        return (
            wall < target,
            f"B7: design on the DICE study in {wall:.0f} s, host propagations "
            f"{r['host_propagations']} for {r['distinct_host_points']} host points "
            f"(target < {target:g} s)",
        )
    return None, f"{name}: no target"


def main(argv=None) -> int:
    try:
        args = parse(argv)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wanted = args.wanted
    # a partial run updates its own entries and keeps the others, each stamped with its run
    out_path = Path(args.out)
    results = (_read_results(out_path) or {}) if args.output.exists else {}
    import middeck

    results["format"] = FORMAT
    stamp = {
        "date_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": machine(),
        "quick": args.quick,
        "middeck": middeck.__version__,
    }
    results.update(stamp)
    if "B1" in wanted:
        from . import b1_basilisk

        results["B1"] = b1_basilisk.run(repeats=3)
    if "B2" in wanted:
        from . import b2_single

        results["B2"] = b2_single.run(repeats=3 if args.quick else 5)
    if "B3" in wanted:
        from . import b3_montecarlo

        results["B3"] = (
            b3_montecarlo.run(runs=40, block=10, stage_runs=10)
            if args.quick
            else b3_montecarlo.run()
        )
    if "B4" in wanted:
        from . import b4_scaling

        results["B4"] = (
            b4_scaling.run(runs=(5, 20, 80), steps=(300, 1200, 4800))
            if args.quick
            else b4_scaling.run()
        )
    if "B5" in wanted:
        from . import b5_verify

        results["B5"] = b5_verify.run(repeats=1 if args.quick else 2)
    if "B6" in wanted:
        from . import b6_airfield

        results["B6"] = b6_airfield.run(quick=args.quick, repeats=3 if args.quick else 5)
    if "B7" in wanted:
        from . import b7_design

        results["B7"] = b7_design.run(quick=args.quick)
    missed = []
    for name in sorted(wanted):
        results[name]["run"] = stamp
        met, text = judge(name, results[name])
        word = {True: "target met", False: "TARGET MISSED", None: "not judged"}[met]
        print(f"{word}: {text}")
        if met is False:
            missed.append(name)
    from middeck.io.atomic import write_json
    from middeck.io.outfile import OutputFileError

    try:
        with args.output as out:  # locked; the target checked again, then replaced whole
            write_json(out.path, results)
    except OutputFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    if missed:
        print(f"{', '.join(missed)} missed {'its' if len(missed) == 1 else 'their'} target")
        return 1 if args.check else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
