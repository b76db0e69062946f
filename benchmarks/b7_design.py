"""B7: ``middeck design`` on the DICE study (examples/dice-design.toml; target: under 5 minutes).

Timed as a user runs it, in a fresh process, with the kernels already compiled (one warm-up run
of ``middeck verify`` on the same scenario fills numba's cache), the closed-loop confirmation in
the process (``--workers 1``). Reported beside the wall time: the envelope searches and the
closed-loop confirmations it spent, the host propagations of the screening model and the
distinct host-side envelope points among them (equal when every host point is propagated once
whatever the designs screened there), and the design found.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "examples" / "dice-design.toml"

COUNT = r"""
import json, sys, time
import middeck
from middeck.params import memo
from middeck.synthesis import design
from middeck.verification import screen
s = middeck.load_scenario(sys.argv[1])
t0 = time.perf_counter()
r = design(s, workers=1)
wall = time.perf_counter() - t0
hosts = screen.HOST_KEYS
print(json.dumps({"wall_s": wall, "host_propagations": screen.HOST_PROPAGATIONS,
                  "distinct_host_points": len(hosts), "headline": r.headline(),
                  "iterations": len(r.iterations), "found": r.found.design,
                  "objective": r.found.objective, "present": r.present.objective,
                  "exit_code": r.exit_code}))
"""


def run(quick: bool = False) -> dict:
    target = 300.0
    with tempfile.TemporaryDirectory() as tmp:
        # warm-up: compile (or load) the kernels of the closed loop with the plenum model
        warm = [sys.executable, "-m", "middeck", "run", str(STUDY), "--out", str(Path(tmp) / "w")]
        subprocess.run([*warm, "--set", "simulation.duration_s=10.0"], capture_output=True)
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", COUNT, str(STUDY)], capture_output=True, text=True, cwd=tmp
        )
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"design failed: {proc.stderr.strip()[-500:]}")
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    res = {
        "wall_s": round(wall, 1),
        "design_s": round(got["wall_s"], 1),
        "target_s": target,
        "met": wall < target,
        "host_propagations": got["host_propagations"],
        "distinct_host_points": got["distinct_host_points"],
        "iterations": got["iterations"],
        "found": got["found"],
        "objective_W": got["objective"],
        "present_W": got["present"],
        "headline": got["headline"],
    }
    print("B7  middeck design on the DICE study (examples/dice-design.toml)")
    print(
        f"    {res['wall_s']:.0f} s in all ({res['design_s']:.0f} s designing), "
        f"{res['iterations']} iterations; host propagations {res['host_propagations']} for "
        f"{res['distinct_host_points']} distinct host-side points; target < {target:.0f} s"
    )
    print(f"    {res['headline']}")
    return res
