"""Air-field benchmark (issue 15): memory of a run's window, and the wrench kernel's cost.

    python -m benchmarks.airfield [--quick]

Memory. A field of 1e6 nodes (100^3 at 0.1 m) and 100 time steps (2.4 GB in float64) is written
to a temporary folder; a fresh process then loads what a 30 s run of the ISS preset can reach
(the cabin box grown by the shell's reach, 31 time steps) and reports the growth of its peak
resident memory during the load, with tracemalloc's peak for the Python-side arrays.

Cost. The compiled air-field wrench (6 and 12 shell points, the synthetic ISS field of
``examples/make_iss_field.py``) against the free-flyer kernel's jet wrench of the same preset
(two diffusers, the disc intercept quadrature), per call, at a point in a diffuser's jet.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

_LOAD = """
import resource, sys, time, tracemalloc
import numpy as np
import netCDF4, xarray
from middeck.airflow import load_for_run
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if sys.argv[2] == "load":
    tracemalloc.start()
    t0 = time.perf_counter()
    mem0 = tracemalloc.get_traced_memory()[0]
    f = load_for_run(sys.argv[1], [-3.653, -0.953, -0.953], [3.653, 0.953, 0.953], np.eye(3),
                     np.zeros(3), 40.0, 30.0, False, 2e9)
    dt = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] - mem0
    print(f.velocity_G.nbytes, peak, dt, f.velocity_G.shape)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base)
"""


def memory(n: int = 100, nt: int = 100) -> dict:
    from middeck.airflow import field_attrs, write_field

    x = np.linspace(-5.0, 5.0, n)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.nc"

        def steps():
            for k in range(nt):
                s = np.empty((n, n, n, 3), dtype=np.float32)
                s[..., 0] = 0.1 + 0.01 * x[:, None, None]
                s[..., 1] = 0.001 * k
                s[..., 2] = -0.05
                yield s

        t0 = time.perf_counter()
        write_field(
            path, x, x, x, np.arange(nt) * 1.0, steps(), field_attrs("b", "b", True), "float32", 1
        )
        t_write = time.perf_counter() - t0
        size = path.stat().st_size
        out = subprocess.run(
            [sys.executable, "-c", _LOAD, str(path), "load"],
            capture_output=True,
            text=True,
            check=True,
            env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"},
        ).stdout.split("\n")
    nbytes, peak, t_load, shape = out[0].split(" ", 3)
    rss_kb = int(out[1])
    return {
        "field_nodes": n**3,
        "field_steps": nt,
        "field_float64_MB": 24 * n**3 * nt / 1e6,
        "file_MB": size / 1e6,
        "write_s": round(t_write, 2),
        "loaded_shape": shape.strip(),
        "loaded_MB": int(nbytes) / 1e6,
        "tracemalloc_peak_MB": int(peak) / 1e6,
        "rss_growth_MB": rss_kb / 1e3,
        "load_s": round(float(t_load), 3),
    }


def kernel_cost(calls: int = 200_000) -> dict:
    import numba as nb

    sys.path.insert(0, str(ROOT / "examples"))
    import middeck
    from middeck import params
    from middeck.core.airfield import air_field_wrench_kernel
    from middeck.engine.flyer import jets_at

    @nb.njit
    def loop_field(n, r, v, q, w, p):
        acc = 0.0
        for i in range(n):
            f, t, _ = air_field_wrench_kernel(r, v, q, w, 1e-3 * i, p)
            acc += f[0] + t[0]
        return acc

    @nb.njit
    def loop_jets(n, r, q, p):
        acc = 0.0
        for i in range(n):
            f, t = jets_at((r[0] + 1e-9 * i, r[1], r[2]), q, p)
            acc += f[0] + t[0]
        return acc

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        import make_iss_field

        make_iss_field.main(["--out", f"{tmp}/iss.nc", "--spacing", "0.1"])
        r = (1.55, 0.02, 0.0)  # 0.95 m below the forward diffuser, in its jet
        q = (0.0, 0.0, 0.0, 1.0)
        for n in (6, 12):
            s = middeck.preset(
                "iss-freeflyer",
                {
                    "disturbances.air_field.enabled": True,
                    "disturbances.air_field.file": f"{tmp}/iss.nc",
                    "disturbances.air_field.shell_points": n,
                    "disturbances.air_field.time_mode": "loop",
                },
            )
            p = params.air_field_params(s)
            args = (r, (0.01, 0.0, 0.0), q, (0.0, 0.0, 0.01), p)
            loop_field(10, *args)
            t0 = time.perf_counter()
            loop_field(calls, *args)
            out[f"air_field_{n}_points_ns"] = round(1e9 * (time.perf_counter() - t0) / calls, 1)
        fp = params.flyer_params(middeck.preset("iss-freeflyer"))
        loop_jets(10, r, q, fp)
        t0 = time.perf_counter()
        loop_jets(calls, r, q, fp)
        out["air_jets_2_diffusers_ns"] = round(1e9 * (time.perf_counter() - t0) / calls, 1)
    return out


def run(quick: bool = False) -> dict:
    return {
        "memory": memory(50 if quick else 100, 20 if quick else 100),
        "kernel": kernel_cost(20_000 if quick else 200_000),
    }


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m benchmarks.airfield")
    ap.add_argument("--quick", action="store_true", help="a 50^3 x 20 field, fewer calls")
    print(json.dumps(run(ap.parse_args().quick), indent=2))
