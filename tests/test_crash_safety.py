"""Data safety: a process killed while writing leaves the previous complete folder, or nothing.

Kills are deterministic: ``MIDDECK_FAULT`` (:mod:`middeck.io.faults`) makes the process SIGKILL
itself at a named point (the k-th file write, the folder's commit, the swap with an old folder,
the n-th sweep block), so what each test inspects does not depend on the machine's speed.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr

from middeck.io.outdir import MANIFEST, OutputFolder, read_manifest

pytestmark = pytest.mark.slow

QUICK = {
    "run": ["--duration", "30"],
    "survey": ["--duration", "30"],
    # (no envelope: the folder's safety does not depend on what the report computes)
    "report": [
        "--no-envelope",
        "--set",
        "simulation.duration_s=30",
        "--set",
        "survey.duration_s=30",
    ]
    + ["--quiet"],
}


def _cli(command, out, fault=None, extra=(), **kw):
    env = {k: v for k, v in os.environ.items() if k != "MIDDECK_FAULT"}
    if fault:
        env["MIDDECK_FAULT"] = fault
    argv = [sys.executable, "-m", "middeck.cli", command, "--preset", "dice-shuttle-1997"]
    argv += ["--out", str(out), *QUICK[command], *extra]
    return subprocess.run(argv, env=env, capture_output=True, text=True, timeout=1200, **kw)


def _complete(folder: Path) -> dict:
    """The manifest of a complete output folder, after checking every file it lists."""
    m = read_manifest(folder)
    assert m is not None and m["state"] == "complete", folder
    listed = {f["path"]: f for f in m["files"]}
    present = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    assert present - {MANIFEST} == set(listed), (present, set(listed))
    for rel, f in listed.items():
        data = (folder / rel).read_bytes()
        assert len(data) == f["bytes"] and hashlib.sha256(data).hexdigest() == f["sha256"], rel
    return m


def _previous(out: Path, kind: str) -> dict:
    """A complete earlier output of ``kind`` in ``out`` (as a command would have left it)."""
    with OutputFolder(out, kind) as f:
        (f.path / "old.txt").write_text("the previous results\n")
    return _complete(out)


def _siblings(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}-"))


@pytest.mark.parametrize(
    "command, faults",
    [
        ("run", ["locked", "write:4", "commit", "swapped"]),  # write:4: files already written
        ("survey", ["write:2", "commit"]),
        ("report", ["commit", "swapped"]),
    ],
)
def test_sigkill_leaves_the_previous_folder_or_nothing(command, faults, tmp_path):
    kind = command
    for fault in faults:
        if fault != "swapped":  # (a new folder is renamed into place: there is no swap)
            # first with nothing there: the kill must leave nothing at the target
            fresh = tmp_path / f"fresh-{fault.replace(':', '')}"
            p = _cli(command, fresh, fault)
            assert p.returncode == -signal.SIGKILL, (fault, p.stderr)
            assert not fresh.exists(), fault
        # then over a complete earlier output: it must stay exactly as it was
        out = tmp_path / f"over-{fault.replace(':', '')}"
        before = _previous(out, kind)
        p = _cli(command, out, fault, ["--force"])
        assert p.returncode == -signal.SIGKILL, (fault, p.stderr)
        if fault == "swapped":  # killed after the new folder was in place: it is complete
            assert _complete(out)["created_utc"] >= before["created_utc"]
            assert not (out / "old.txt").exists()
        else:
            assert _complete(out) == before and (out / "old.txt").exists(), fault
        # the next writer cleans up whatever the killed one left beside the folder
        p = _cli(command, out, None, ["--force"])
        assert p.returncode == 0, p.stderr
        assert not (out / "old.txt").exists() and _complete(out)["kind"] == kind
        assert _siblings(out) == []


def test_a_stopped_writer_holds_the_folder_and_a_second_one_is_refused(tmp_path):
    out = tmp_path / "hold"
    env = {**os.environ, "MIDDECK_FAULT": "commit=stop"}  # stops itself, lock held, results made
    argv = [sys.executable, "-m", "middeck.cli", "run", "--preset", "dice-shuttle-1997"]
    first = subprocess.Popen(
        [*argv, "--out", str(out), "--seed", "1", *QUICK["run"]],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_stopped(first)
        assert not out.exists()  # nothing in place while the first is unfinished
        second = _cli("run", out, None, ["--seed", "2"])
        lines = second.stderr.strip().splitlines()
        assert second.returncode == 2 and len(lines) == 1
        assert lines[0].startswith("error: --out:") and "another middeck command" in lines[0]
        forced = _cli("run", out, None, ["--seed", "2", "--force"])
        assert forced.returncode == 2 and "another middeck command" in forced.stderr
    finally:
        first.send_signal(signal.SIGCONT)
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    _complete(out)
    assert json.loads((out / "summary.json").read_text())["seed"] == 1  # wholly the first's
    assert _siblings(out) == []


def _wait_stopped(p: subprocess.Popen, timeout: float = 900.0) -> None:
    """Wait until ``p`` has stopped itself (state T) or ended; a state, not a time window."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if p.poll() is not None:
            raise AssertionError(f"the writer ended early: {p.communicate()}")
        state = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        if state == "T":
            return
        time.sleep(0.05)
    raise TimeoutError("the writer never reached its commit")


def test_sigkill_of_a_whole_sweep_then_resume_gives_every_run_once(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'base = "dice-shuttle-1997"\nruns = 30\nseed = 3\nblock_size = 2\n'
        'record = ["position"]\nrecord_every = 100\n'
        '[set]\n"simulation.duration_s" = 60.0\n'
    )
    out = tmp_path / "s.zarr"
    argv = [sys.executable, "-m", "middeck.cli", "sweep", str(sweep), "--out", str(out)]
    argv += ["--workers", "2", "--quiet"]
    # the client kills its whole process group (itself and its local workers) after 3 blocks
    p = subprocess.run(
        argv,
        env={**os.environ, "MIDDECK_FAULT": "block:3=killgroup"},
        start_new_session=True,
        capture_output=True,
        timeout=1200,
    )
    assert p.returncode == -signal.SIGKILL
    assert read_manifest(out)["kind"] == "sweep"  # the store was made whole before any block
    with xr.open_zarr(out, consolidated=False) as ds:
        partial = ds.done.values.copy()
    assert (partial > 0).sum() == 6 and set(partial) == {0, 1}  # exactly three blocks of two
    r = subprocess.run(
        [*argv, "--resume"],
        env={k: v for k, v in os.environ.items() if k != "MIDDECK_FAULT"},
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert r.returncode == 0, r.stderr
    assert "12 blocks (24 runs) written" in r.stdout and "3 already done" in r.stdout
    with xr.open_zarr(out, consolidated=False) as ds:
        assert (ds.done.values == 1).all()  # every run exactly once
        assert (ds.status.values == 0).all() and (ds.seed.values >= 0).all()
