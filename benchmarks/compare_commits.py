"""B2 and B3 of this checkout beside those of another commit, interleaved, in one run.

``python -m benchmarks.compare_commits --base REV [--repeats 5] [--runs 200]`` checks REV out into
a temporary git worktree (removed afterwards), then alternates the two trees' measurements in
fresh processes (each tree imports its own ``src``): B2, one DICE 420 s closed-loop run through
``middeck.simulate`` with its caches warm (the median of 5 calls per process), and B3 in one
process, ``--runs`` DICE runs of 4200 steps through the batch engine (``middeck.sim.batch``, every
fan on, the seeds differing), as microseconds per run-step. Each tree compiles its kernels
first (a warm-up process). The figure of each is the median over ``--repeats`` processes; the
ratio ``this / base`` is printed beside the 3 % target of issue 23 (a change of structure must
cost nothing).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MEASURE = r"""
import json, statistics, sys, time
import middeck
from middeck.sim.batch import RunSpec, iter_runs
kind, n = sys.argv[1], int(sys.argv[2])
s = middeck.preset("dice-shuttle-1997")
if kind == "B2":
    middeck.simulate(s)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        middeck.simulate(s)
        times.append(time.perf_counter() - t0)
    print(json.dumps({"ms": 1e3 * statistics.median(times)}))
else:
    specs = [RunSpec(s.with_overrides({"simulation.seed": 1000 + i}), 1000 + i) for i in range(n)]
    list(iter_runs(specs[:2], record=[]))
    t0 = time.perf_counter()
    for _ in iter_runs(specs, record=[]):
        pass
    dt = time.perf_counter() - t0
    print(json.dumps({"us_per_run_step": 1e6 * dt / (n * s.simulation.steps)}))
"""


def _measure(tree: Path, kind: str, n: int) -> float:
    env_path = str(tree / "src")
    out = subprocess.run(
        [sys.executable, "-c", MEASURE, kind, str(n)],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin", "HOME": str(Path.home())},
        cwd=tempfile.gettempdir(),
    )
    value = json.loads(out.stdout.strip().splitlines()[-1])
    return value["ms"] if kind == "B2" else value["us_per_run_step"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the commit to compare with")
    ap.add_argument("--repeats", type=int, default=5, help="processes per tree and benchmark")
    ap.add_argument("--runs", type=int, default=200, help="runs of the B3 batch")
    ap.add_argument("--out", default=None, help="write the figures as JSON to this file")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="middeck-base-") as tmp:
        base = Path(tmp) / "base"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(base), args.base],
            check=True,
        )
        try:
            trees = {"base": base, "this": ROOT}
            for tree in trees.values():  # compile (or load) each tree's kernels first
                _measure(tree, "B2", 1)
            got = {(t, k): [] for t in trees for k in ("B2", "B3")}
            for _ in range(args.repeats):
                for kind in ("B2", "B3"):
                    for name, tree in trees.items():  # interleaved: load drifts alike
                        got[(name, kind)].append(_measure(tree, kind, args.runs))
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False
            )
    result = {"base": args.base, "repeats": args.repeats, "b3_runs": args.runs}
    for kind, unit in (("B2", "ms per 420 s run"), ("B3", "us per run-step")):
        b = statistics.median(got[("base", kind)])
        t = statistics.median(got[("this", kind)])
        result[kind] = {"base": b, "this": t, "ratio": t / b, "unit": unit}
        verdict = "within" if t / b <= 1.03 else "BEYOND"
        print(f"{kind}: this {t:.3f} vs base {b:.3f} {unit}: ratio {t / b:.3f} ({verdict} 3 %)")
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
