"""Digests of what middeck computes for the presets and the examples, to pin a refactoring.

``python tests/digests.py --write`` records them in ``tests/data/digests.json`` (from the commit
before a change of structure); ``tests/test_digests.py`` recomputes them and compares. A digest
is the SHA-256 of each output's values: every variable of ``run.nc`` and ``survey.nc`` (its bytes,
dtype, shape and dims, and its attributes) and ``verify.json`` (every requirement's values and
points), with what records when and where a run was made left out (creation time, version, the
scenario's provenance text, wall-clock seconds).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "digests.json"

CASES = {
    "dice-shuttle-1997": ("preset", "dice-shuttle-1997"),
    "iss-freeflyer": ("preset", "iss-freeflyer"),
    "dice-air-system": ("file", "examples/dice-air-system.toml"),
    "dice-wheels": ("file", "examples/dice-wheels.toml"),
    "iss-air-system": ("file", "examples/iss-air-system.toml"),
}
SWEEPS = {"sweep": "examples/sweep.toml", "iss-failures": "examples/iss-failures.toml"}
SKIP_ATTRS = {"created_utc", "middeck_version", "source", "scenario_toml", "history"}


def _scenario(kind: str, name: str):
    import middeck

    return middeck.preset(name) if kind == "preset" else middeck.load_scenario(ROOT / name)


def _dataset_digest(ds) -> dict:
    out = {}
    for name in sorted([*ds.coords, *ds.data_vars]):
        v = ds[name]
        h = hashlib.sha256()
        a = np.ascontiguousarray(v.values)
        h.update(str((a.dtype.str, a.shape, v.dims)).encode())
        h.update(a.tobytes() if a.dtype != object else repr(a.tolist()).encode())
        attrs = {k: str(x) for k, x in v.attrs.items() if k not in SKIP_ATTRS}
        h.update(json.dumps(attrs, sort_keys=True).encode())
        out[name] = h.hexdigest()[:16]
    summary = ds.attrs.get("summary_json")
    if summary:
        s = json.loads(summary)
        s.pop("seconds", None)
        out["summary_json"] = hashlib.sha256(json.dumps(s, sort_keys=True).encode()).hexdigest()[
            :16
        ]
    return out


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _verify_digest(res) -> dict:
    d = res.to_dict()
    d.pop("seconds", None)
    return {
        r["key"]: hashlib.sha256(
            json.dumps(r, sort_keys=True, default=_plain).encode()
        ).hexdigest()[:16]
        for r in d["requirements"]
    } | {"headline": d["headline"]}


def compute(cases=None, verify: bool = True) -> dict:
    """The digests of every case: its run, survey and (with an envelope) verify."""
    import middeck

    out = {}
    for case, (kind, name) in CASES.items():
        if cases is not None and case not in cases:
            continue
        s = _scenario(kind, name)
        entry = {"run": _dataset_digest(middeck.simulate(s))}
        entry["survey"] = _dataset_digest(middeck.survey(s))
        if verify and s.envelope is not None:
            entry["verify"] = _verify_digest(middeck.verify(s, workers=1))
        out[case] = entry
    for case, name in SWEEPS.items():
        if cases is not None and case not in cases:
            continue
        out[case] = {"sweep": _sweep_digest(ROOT / name)}
    return out


def _sweep_digest(path: Path) -> dict:
    """The digest of a sweep file's store, written by ``middeck sweep`` in this process."""
    import tempfile

    import xarray as xr

    from middeck import cli

    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "s.zarr"
        code = cli.main(["sweep", str(path), "--out", str(store), "--workers", "1", "--quiet"])
        if code != 0:
            raise RuntimeError(f"middeck sweep {path} exited {code}")
        with xr.open_zarr(store) as ds:
            return _dataset_digest(ds.load())


ENV_FLAG = "MIDDECK_DIGESTS_PORTABLE"


def portable_env() -> dict:
    """The environment the digests are computed in: numpy's AVX-512 kernels switched off.

    numpy dispatches its ufuncs (``exp``, ``sin``, ...) to AVX-512 code where the CPU has it, and
    those round differently in the last bit from the AVX2 ones; the difference grows through a
    run. With them off, an AVX-512 machine gives the digests an AVX2 machine records (checked on
    this project's machines: the recorded digests were made on one without AVX-512).
    """
    import os

    from numpy._core._multiarray_umath import __cpu_features__

    off = [k for k, on in __cpu_features__.items() if on and ("AVX512" in k or k == "X86_V4")]
    env = dict(os.environ)
    if off:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(off)
    env[ENV_FLAG] = "1"
    return env


def compute_portable() -> dict:
    """:func:`compute` in a fresh process under :func:`portable_env` (its sweeps' workers too)."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "digests.json"
        proc = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), "--json", str(result)],
            env=portable_env(),
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"tests/digests.py exited {proc.returncode}:\n{proc.stderr[-4000:]}")
        return json.loads(result.read_text())


def main(argv=None) -> int:
    import os

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"write {DATA.relative_to(ROOT)}")
    ap.add_argument("--json", metavar="FILE", help="write the digests to FILE (else stdout)")
    args = ap.parse_args(argv)
    got = compute() if os.environ.get(ENV_FLAG) == "1" else compute_portable()
    if args.write:
        DATA.parent.mkdir(parents=True, exist_ok=True)
        import subprocess

        commit = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
        DATA.write_text(json.dumps({"commit": commit, "digests": got}, indent=1) + "\n")
        print(f"wrote {DATA}")
    elif args.json:
        Path(args.json).write_text(json.dumps(got, indent=1) + "\n")
    else:
        json.dump(got, sys.stdout, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
