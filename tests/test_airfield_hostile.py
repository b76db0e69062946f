"""Hostile inputs to the air field and its import (an outside audit): one clean line, exit 2.

Each kind the audit found has its cases here, made by the test (they need a field file):

1. special files where a field is expected (a FIFO, a device, a socket, a folder that is not a
   Zarr store, a Zarr store holding a FIFO), for every command that reads the field;
2. velocities that are not cabin air (the NetCDF default fill value of a variable never written,
   NaN, infinities, a speed beyond :data:`MAX_FIELD_SPEED_M_S`), refused with the variable and
   the first bad index where a run reads its block and where ``airflow show`` reads the whole
   file; positions that are not finite never make an index in the kernels; a worker process
   that dies is exit 3 naming its runs;
3. ``airflow import``: non-finite or negative options, valid inputs that used to crash (moving
   samples, one time step, duplicated samples), a grid too large for memory, and its output file
   (no folder left on an error, a killed writer's temporary removed, a lock against a second
   writer, no Zarr output);
4. columns that are not used: a note naming them (import), an error naming them (force tables,
   in ``tests/bad_inputs``: ``read_csv_extra_column``, ``read_csv_two_positions``,
   ``read_csv_long_row``).
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from middeck import cli
from middeck.airflow import AirflowError, field_attrs, load_for_run
from middeck.airflow.field import MAX_FIELD_SPEED_M_S, NETCDF_DEFAULT_FILL
from middeck.core import airfield as af
from middeck.io.outfile import OutputFile

KEY = "disturbances.air_field.file"
# the ISS cabin box is +-3.5 x 0.8 x 0.8 m; this field covers it with the shell's reach
X, Y, Z = np.linspace(-4.0, 4.0, 9), np.linspace(-1.5, 1.5, 5), np.linspace(-1.5, 1.5, 5)
TIMES = np.array([0.0, 1.0, 2.0, 3.0])


def _field(path: Path, change=None, dtype="f8", attrs=None, never_written=()):
    """A small ISS field (dims (time, z, y, x)) written with netCDF4 directly, so that a value
    can be set anywhere and a variable left unwritten (it then reads as the default fill)."""
    import netCDF4

    with netCDF4.Dataset(path, "w") as nc:
        nc.setncatts(field_attrs("hostile", "tests", True))
        nc.createDimension("time", TIMES.size)
        tv = nc.createVariable("time", "f8", ("time",))
        tv.units = "s"
        tv[:] = TIMES
        for a, c in zip("xyz", (X, Y, Z), strict=True):
            nc.createDimension(a, c.size)
            v = nc.createVariable(a, "f8", (a,))
            v.units = "m"
            v[:] = c
        for name in "uvw":
            v = nc.createVariable(
                name, dtype, ("time", "z", "y", "x"), fill_value=(attrs or {}).get(name)
            )
            v.units = "m s-1"
            if name in never_written:
                continue
            data = np.full((TIMES.size, Z.size, Y.size, X.size), 0.05)
            for (var, index), value in (change or {}).items():
                if var == name:
                    data[index] = value
            v.set_auto_mask(False)
            v[:] = data
    return path


def _scenario(path) -> list[str]:
    return [
        "--preset",
        "iss-freeflyer",
        "--set",
        "disturbances.air_field.enabled=true",
        "--set",
        f'disturbances.air_field.file="{path}"',
        "--set",
        "simulation.duration_s=2.0",
        "--set",
        "survey.duration_s=2.0",
    ]


def _sweep_file(folder: Path, field: Path) -> Path:
    p = folder / "sweep.toml"
    p.write_text(
        'base = "iss-freeflyer"\nruns = 2\nrecord = ["position"]\n[set]\n'
        f'"disturbances.air_field.enabled" = true\n"disturbances.air_field.file" = "{field}"\n'
        '"simulation.duration_s" = 2.0\n'
    )
    return p


def _one_error(argv, capsys, code=2, notes=False):
    """Run the CLI in process: the exit code, exactly one ``error:`` line, no traceback (and
    nothing else on stderr, unless ``notes``: a run may say that its kernels compile first)."""
    got = cli.main(argv)
    out, err = capsys.readouterr()
    lines = [ln for ln in err.strip().splitlines() if ln]
    if notes:
        lines = [ln for ln in lines if not ln.startswith("note: ")]
    assert got == code, (argv, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
    assert "Traceback" not in err and "internal error" not in err
    return lines[0]


UNBLOCK = """
import os, sys, time
time.sleep(float(sys.argv[2]))
try:
    os.close(os.open(sys.argv[1], os.O_WRONLY | os.O_NONBLOCK))
except OSError:
    pass
"""


@contextlib.contextmanager
def _unblocked(fifo: Path, after_s: float = 120.0):
    """A safety net only: if a reader blocks on the FIFO (the bug this file tests), a helper
    process opens its write end after ``after_s`` so that the reader sees the end of the file
    and the test fails instead of hanging (a thread cannot: the blocked open holds the GIL). A
    correct command never opens the FIFO, and the helper is stopped at once."""
    helper = subprocess.Popen([sys.executable, "-c", UNBLOCK, str(fifo), str(after_s)])
    try:
        yield
    finally:
        helper.kill()
        helper.wait()


# --------------------------------------------------------------------------- 1. special files
def _fifo(folder: Path) -> Path:
    p = folder / "pipe.nc"
    os.mkfifo(p)
    return p


def _fifo_link(folder: Path) -> Path:
    os.mkfifo(folder / "pipe")
    (folder / "link.nc").symlink_to(folder / "pipe")
    return folder / "link.nc"


def _socket(folder: Path) -> Path:
    p = folder / "s.nc"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(p))
    s.close()  # the socket file stays
    return p


def _plain_folder(folder: Path) -> Path:
    p = folder / "field.nc"
    p.mkdir()
    (p / "notes.txt").write_text("not a field")
    return p


def _zarr_with_fifo(folder: Path) -> Path:
    import xarray as xr

    g = np.zeros((X.size, Y.size, Z.size))
    ds = xr.Dataset(
        {n: (("x", "y", "z"), g, {"units": "m/s"}) for n in "uvw"},
        coords={a: (a, c, {"units": "m"}) for a, c in zip("xyz", (X, Y, Z), strict=True)},
    )
    p = folder / "f.zarr"
    ds.to_zarr(p, consolidated=False)
    chunk = next(q for q in sorted((p / "u").rglob("*")) if q.is_file() and q.name != "zarr.json")
    chunk.unlink()
    os.mkfifo(chunk)  # reading this chunk would wait for a writer for ever
    return p


SPECIAL = {
    # name: (maker, what the message says)
    "fifo": (_fifo, "is a FIFO, not a regular file"),
    "symlink_to_fifo": (_fifo_link, "is a FIFO"),
    "dev_zero": (lambda folder: Path("/dev/zero"), "is a device"),
    "socket": (_socket, "is a socket"),
    "folder_not_zarr": (_plain_folder, "is a folder but not a Zarr store"),
    "zarr_holding_a_fifo": (_zarr_with_fifo, "is a FIFO; a store holds only regular files"),
}


@pytest.mark.parametrize("name", list(SPECIAL))
def test_a_special_file_as_the_air_field_is_refused_by_every_command(name, tmp_path, capsys):
    folder = tmp_path / "in"
    folder.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    maker, says = SPECIAL[name]
    path = maker(folder)
    fifo = next((p for p in [path, *folder.rglob("*")] if p.is_fifo()), None)
    commands = [
        ["check", *_scenario(path)],
        ["run", *_scenario(path), "--out", str(out / "r")],
        ["survey", *_scenario(path), "--out", str(out / "s")],
        ["verify", *_scenario(path), "--quiet", "--workers", "1", "--out", str(out / "v")],
        ["sweep", str(_sweep_file(folder, path)), "--out", str(out / "w.zarr"), "--quiet"],
    ]
    with _unblocked(fifo) if fifo else contextlib.nullcontext():
        for argv in commands:
            line = _one_error(argv, capsys)
            assert line.startswith(f"error: {KEY}: "), (argv, line)
            assert says in line, (argv, line)
        line = _one_error(["airflow", "show", str(path)], capsys)
        assert says in line
    assert not any(out.iterdir()), list(out.iterdir())  # no store, no lock, no temporary


# --------------------------------------------------------------------------- 2. values
AT = (1, 2, 3, 7)  # (time, z, y, x) in the file
WHERE = "u[time=1, z=2, y=3, x=7] (time 1 s, z 0 m, y 0.75 m, x 3 m)"
VALUES = {
    # name: (field maker arguments, what the message says)
    "fill_value_never_written": (
        {"never_written": ("u",)},
        "u[time=0, z=0, y=0, x=0] (time 0 s, z -1.5 m, y -1.5 m, x -4 m): 9.96921e+36, the "
        "NetCDF default fill value (a value never written)",
    ),
    "fill_value_float32": (
        {"dtype": "f4", "change": {("u", AT): NETCDF_DEFAULT_FILL}},
        f"{WHERE}: 9.96921e+36, the NetCDF default fill value",
    ),
    "fill_value_marked": (
        {"attrs": {"u": -999.0}, "change": {("u", AT): -999.0}},
        f"{WHERE}: NaN (a missing value",
    ),
    "nan": ({"change": {("u", AT): np.nan}}, f"{WHERE}: NaN"),
    "inf": ({"change": {("u", AT): np.inf}}, f"{WHERE}: inf (infinite)"),
    "minus_inf": ({"change": {("u", AT): -np.inf}}, f"{WHERE}: -inf (infinite)"),
    "beyond_the_bound": (
        {"change": {("u", AT): 60.0}},
        f"{WHERE}: 60 m/s, beyond the 50 m/s bound for cabin air",
    ),
    "speed_beyond_the_bound": (
        {"change": {("u", AT): 30.0, ("v", AT): 30.0, ("w", AT): 30.0}},
        "speed |(u, v, w)|[time=1, z=2, y=3, x=7] (time 1 s, z 0 m, y 0.75 m, x 3 m): 51.96 m/s",
    ),
}


@pytest.mark.parametrize("name", list(VALUES))
def test_velocities_that_are_not_cabin_air_are_refused_where_they_are_read(name, tmp_path, capsys):
    kwargs, says = VALUES[name]
    path = _field(tmp_path / "f.nc", **kwargs)
    out = tmp_path / "out"
    out.mkdir()
    # the whole file (show), and the block a run and a survey read (exit 2, nothing written:
    # the run used to stop at exit 3 blaming an unstable gain, or crash on a larger grid)
    assert says in _one_error(["airflow", "show", str(path)], capsys)
    for cmd in ("run", "survey"):
        line = _one_error([cmd, *_scenario(path), "--out", str(out / cmd)], capsys)
        assert line.startswith(f"error: {KEY}: {path}: ") and says in line, line
    assert not any(out.iterdir())
    with pytest.raises(AirflowError) as info:
        load_for_run(path, [-4] * 3, [4] * 3, np.eye(3), np.zeros(3), 0.0, 3.0, False, 1e9)
    assert says in str(info.value)


def test_the_speed_bound_is_inclusive_and_a_window_beside_a_bad_value_loads(tmp_path):
    path = _field(
        tmp_path / "f.nc", change={("u", AT): MAX_FIELD_SPEED_M_S, ("v", AT): 0.0, ("w", AT): 0.0}
    )
    f = load_for_run(path, [-4] * 3, [4] * 3, np.eye(3), np.zeros(3), 0.0, 3.0, False, 1e9)
    assert f.velocity_G[AT[0], AT[3], AT[2], AT[1], 0] == MAX_FIELD_SPEED_M_S
    bad = _field(tmp_path / "g.nc", change={("u", (3, 2, 3, 7)): np.nan})  # at t = 3 s only
    f = load_for_run(bad, [-4] * 3, [4] * 3, np.eye(3), np.zeros(3), 0.0, 1.5, False, 1e9)
    assert f.velocity_G.shape[0] == 3  # steps 0 .. 2 (0 .. 2 s): the run never reaches the NaN


def _bundle(outside, n=6):
    vel = np.full((2, 6, 5, 4, 3), 0.1)
    shell = af.sphere_shell(n, 0.15, 0.1)
    return af.grid_air_field(
        vel, [-1, -1, -1], [0.4, 0.5, 0.6], *shell, 1.2, dt=1.0, outside=outside
    )


BAD_POSITIONS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 9.2e18, -9.3e18]


@pytest.mark.parametrize("outside", ["zero", "nearest", "stop"])
def test_a_position_that_is_not_finite_never_makes_an_index(outside):
    """A NaN, infinite or huge position is outside the field and its wind finite (it used to
    become int64's minimum, an index far outside the array: a segmentation fault)."""
    p = _bundle(outside)
    for bad in BAD_POSITIONS:
        for a in range(3):
            r = [0.1, 0.2, 0.3]
            r[a] = bad
            for t in (0.5, math.nan, 1e300):
                u, out = af.air_velocity_kernel(tuple(r), t, p)
                assert out and np.all(np.isfinite(u)), (bad, a, t, u)
                u_np, out_np = af.air_velocity_C(np.array(r), t, p)
                assert out_np and np.all(np.isfinite(u_np))
                np.testing.assert_allclose(u, u_np, rtol=1e-12)
            assert af.shell_outside_kernel(tuple(r), (0.0, 0.0, 0.0, 1.0), p) == 6
            _, _, n_out = af.air_field_wrench_kernel(
                tuple(r), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.5, p
            )
            assert n_out == 6
    k, w = af.field_time_index_kernel(math.nan, p)
    assert k == 0 and w == 0.0


def test_the_jets_table_takes_no_index_from_a_nan():
    from middeck.core import airjets as aj

    table = aj.intercept_table().ravel()
    for d, sigma in ((math.nan, 0.1), (0.1, math.nan), (math.inf, 0.1), (0.0, 0.0)):
        # no intercept (it used to be NaN, from a table index made of a NaN)
        assert aj.tabulated_intercept_kernel(d, 0.15, sigma, table) == (0.0, 0.0), (d, sigma)


def test_a_dead_verify_worker_names_its_runs():
    from middeck.sim.survey import WorkerDied
    from middeck.verification import confirm

    point = confirm.Point({"cabin.pressure_psi": 10.0})
    err = confirm._worker_died([(point, "hold", 7), (point, "step", 7)])
    assert isinstance(err, WorkerDied)
    assert str(err).startswith(
        'verify: the hold of envelope point {"cabin.pressure_psi": 10.0} with seed 7 and 1 more '
        "runs: the worker process flying them died on all 4 attempts"
    )


@pytest.mark.slow
@pytest.mark.cluster
def test_a_sweep_whose_worker_dies_exits_3_naming_the_runs(tmp_path, capsys, monkeypatch):
    """A worker killed while it flies a block (SIGKILL, as a segmentation fault would end it):
    exit 3 with one line naming the block's runs, the lock released (it used to be an internal
    error, exit 4, after 8 resubmissions)."""
    import dask
    import distributed  # noqa: F401 - its defaults in dask's config before the set below, which
    # would otherwise remove the whole "distributed" table on leaving (and break later clients)

    sweep = tmp_path / "s.toml"
    sweep.write_text(
        'base = "dice-shuttle-1997"\nruns = 3\nblock_size = 2\nrecord = ["position"]\n'
        '[set]\n"simulation.duration_s" = 1.0\n'
    )
    monkeypatch.setenv("MIDDECK_FAULT", "task")  # every worker dies as it starts a block
    store = tmp_path / "s.zarr"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        line = _one_error(
            ["sweep", str(sweep), "--out", str(store), "--workers", "1", "--quiet"],
            capsys,
            3,
            notes=True,
        )
    assert line.startswith("error: sweep: runs 0-1 (block 0 of 2)") or line.startswith(
        "error: sweep: run 2 (block 1 of 2)"
    ), line
    assert "the worker process flying them died (killed by a signal" in line
    assert not [p for p in tmp_path.iterdir() if "middeck-lock" in p.name]


# --------------------------------------------------------------------------- 3. import
def _samples(n=120, seed=0, box=1.0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-box, box, (n, 3))
    return pts, np.column_stack([0.1 + 0.02 * pts[:, 0], 0.03 * pts[:, 1], -0.01 + 0 * pts[:, 2]])


def _xyz(path, pts, vel):
    np.savetxt(path, np.hstack([pts, vel]), fmt="%.9g")
    return str(path)


def _csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    return str(path)


def _bad_imports(folder: Path):
    """(argv, what the message says) of inputs that exited 4 or gave a false reason."""
    pts, vel = _samples()
    good = _xyz(folder / "good.txt", pts, vel)
    two = [good, _xyz(folder / "good_2.txt", pts, vel)]
    dup = np.vstack([pts, pts[:3]])
    vdup = np.vstack([vel, vel[:3] + 0.01])
    far = pts.copy()
    far[5, 1] = 1e300
    fast = vel.copy()
    fast[9] = [60.0, 0.0, 0.0]
    big_name = folder / "s_100000000000000000000.txt"
    _xyz(big_name, pts, vel)
    return {
        "dt_nan": ([*two, "--dt", "nan"], "--dt: must be a finite number > 0 (got nan)"),
        "dt_inf": ([*two, "--dt", "inf"], "--dt: must be a finite number > 0 (got inf)"),
        "t0_nan": ([*two, "--dt", "1", "--t0", "nan"], "--t0: must be a finite number"),
        "t0_inf": ([*two, "--dt", "1", "--t0=-inf"], "--t0: must be a finite number"),
        "t0_swallows_dt": ([*two, "--dt", "1e-9", "--t0", "1e9"], "times are not increasing"),
        "seed_negative": ([good, "--seed", "-1"], "--seed: must be a whole number >= 0 (got -1)"),
        "spacing_inf": ([good, "--spacing", "inf"], "--spacing: must be a finite number > 0"),
        "duplicates_that_disagree": (
            [_xyz(folder / "dup.txt", dup, vdup)],
            "dup.txt line 1 and line 121: two samples at the same position",
        ),
        "position_beyond_the_bound": (
            [_xyz(folder / "far.txt", far, vel)],
            "far.txt line 6: the position (",
        ),
        "speed_beyond_the_bound": (
            [_xyz(folder / "fast.txt", pts, fast)],
            "fast.txt line 10: a speed of 60 m/s, beyond the 50 m/s bound for cabin air",
        ),
        "time_from_name_beyond_the_bound": (
            [str(big_name), "--time-from-name", "s"],
            "the time 1e+20 s from the name is beyond 1e+10 s",
        ),
        "grid_beyond_memory": (
            [good, "--spacing", "0.0005"],
            "GB to import (80 bytes a node and 250 MB), more than",
        ),
    }


def test_bad_import_options_and_samples_are_one_error_line(tmp_path, capsys):
    folder = tmp_path / "in"
    folder.mkdir()
    out = tmp_path / "new" / "sub" / "f.nc"  # its folders must not be made
    cases = _bad_imports(folder)
    for name, (argv, says) in cases.items():
        line = _one_error(["airflow", "import", *argv, "--out", str(out)], capsys)
        assert says in line, (name, line)
        assert not (tmp_path / "new").exists(), name
    assert len(cases) == 12


def _valid_imports(folder: Path):
    """(argv, what the printout says) of valid inputs that used to crash (exit 4)."""
    moving = folder / "moving"
    moving.mkdir()
    for k in range(3):  # different points at every step, and not in the first step's box
        pts, vel = _samples(seed=k, box=1.0 + 0.1 * k)
        _xyz(moving / f"step_{k}.txt", pts, vel)
    pts, vel = _samples()
    one_csv = _csv(
        folder / "one.csv",
        ["t", "x", "y", "z", "u", "v", "w"],
        [[0.5, *p, *q] for p, q in zip(pts, vel, strict=True)],
    )
    counts = _csv(  # steps of different sizes in one CSV
        folder / "counts.csv",
        ["time", "x", "y", "z", "vx", "vy", "vz"],
        [
            [t, *p, *q]
            for t in (0.0, 1.0)
            for p, q in zip(pts[: 120 - 40 * int(t)], vel[: 120 - 40 * int(t)], strict=True)
        ],
    )
    twice = _xyz(folder / "twice.txt", np.vstack([pts, pts]), np.vstack([vel, vel]))
    return {
        "moving_samples": ([str(moving), "--dt", "0.5"], "imported 3 steps of 120 points"),
        "one_step_in_a_csv": ([one_csv], "one step at 0.5 s (steady)"),
        "one_file_with_dt": ([_xyz(folder / "a.txt", pts, vel), "--dt", "2"], "one step at 0 s"),
        "steps_of_different_sizes": ([counts], "imported 2 steps of 120 points"),
        "every_sample_twice": ([twice], "imported 1 step of 120 points"),
    }


def test_valid_imports_that_used_to_crash_write_a_field_show_accepts(tmp_path, capsys):
    folder = tmp_path / "in"
    folder.mkdir()
    for k, (name, (argv, says)) in enumerate(_valid_imports(folder).items()):
        out = tmp_path / f"f{k}.nc"
        code = cli.main(["airflow", "import", *argv, "--out", str(out)])
        got, err = capsys.readouterr()
        assert code == 0 and says in got, (name, got, err)
        assert all(ln.startswith("note: ") for ln in err.splitlines()), (name, err)
        if name == "every_sample_twice":  # it used to say "every sample is at the same position"
            assert "120 repeated samples (same position and velocity) taken once" in err
        assert cli.main(["airflow", "show", str(out)]) == 0, name
        capsys.readouterr()


def test_import_is_written_whole_under_a_lock_and_cleans_a_killed_writers_temporary(
    tmp_path, capsys
):
    pts, vel = _samples()
    good = _xyz(tmp_path / "good.txt", pts, vel)
    out = tmp_path / "new" / "f.nc"
    # a later input that is malformed: the error comes while writing; nothing stays, not even
    # the folder made for it
    bad = tmp_path / "good_9.txt"
    bad.write_text("0 0 0 0.1 0 nan\n" * 10)
    line = _one_error(["airflow", "import", good, str(bad), "--dt", "1", "--out", str(out)], capsys)
    assert "good_9.txt line 1: not a finite number" in line
    assert not (tmp_path / "new").exists()
    # a killed writer's temporary (and lock file) beside the target: the next writer removes it
    out.parent.mkdir()
    probe = OutputFile(out, "an air field", lambda p: True)
    stale = out.parent / (probe._sibling("tmp") + "-killed1")
    stale.write_bytes(b"half a field")
    assert cli.main(["airflow", "import", good, "--out", str(out)]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in out.parent.iterdir()) == ["f.nc"]
    # a second writer while the first holds the lock: refused at once, the first's file stays
    before = out.read_bytes()
    with OutputFile(out, "an air field", lambda p: True, force=True) as first:
        line = _one_error(["airflow", "import", good, "--out", str(out), "--force"], capsys)
        assert "another middeck command is writing" in line
        first.path.write_bytes(before)
    # no Zarr output (import writes NetCDF), no folder, no FIFO (never opened)
    for target, says in (
        (tmp_path / "f.zarr", "airflow import writes NetCDF"),
        (tmp_path, "is a folder"),
    ):
        assert says in _one_error(["airflow", "import", good, "--out", str(target)], capsys)
    fifo = tmp_path / "pipe.nc"
    os.mkfifo(fifo)
    with _unblocked(fifo):
        line = _one_error(["airflow", "import", good, "--out", str(fifo), "--force"], capsys)
    assert "not a regular file" in line


@pytest.mark.slow
def test_a_killed_import_leaves_the_old_field_and_the_next_cleans_up(tmp_path):
    pts, vel = _samples()
    good = _xyz(tmp_path / "good.txt", pts, vel)
    out = tmp_path / "f.nc"
    argv = [sys.executable, "-m", "middeck.cli", "airflow", "import", good, "--out", str(out)]
    assert subprocess.run(argv, capture_output=True).returncode == 0
    before = out.read_bytes()
    env = {**os.environ, "MIDDECK_FAULT": "write"}
    p = subprocess.run([*argv, "--force"], capture_output=True, env=env)
    assert p.returncode == -9  # killed between writing the temporary and renaming it
    assert out.read_bytes() == before and len(list(tmp_path.iterdir())) > 3  # temp and lock left
    assert subprocess.run([*argv, "--force"], capture_output=True).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.nc", "good.txt"]


# --------------------------------------------------------------------------- 4. unused columns
def test_columns_the_import_does_not_use_are_named(tmp_path, capsys):
    pts, vel = _samples()
    csv = _csv(
        tmp_path / "s.csv",
        ["x", "y", "z", "u", "v", "w", "pressure", "temperature"],
        [[*p, *q, 101325, 293] for p, q in zip(pts, vel, strict=True)],
    )
    assert cli.main(["airflow", "import", csv, "--out", str(tmp_path / "a.nc")]) == 0
    err = capsys.readouterr().err
    assert (
        "note: " in err
        and "ignored the columns pressure, temperature (used: x, y, z, u, v, w)" in err
    )
    both = _csv(
        tmp_path / "b.csv",
        ["x", "y", "z", "vx", "vy", "vz", "u", "v", "w"],
        [[*p, *q, *q] for p, q in zip(pts, vel, strict=True)],
    )
    assert cli.main(["airflow", "import", both, "--out", str(tmp_path / "b.nc")]) == 0
    assert "ignored the columns u, v, w (used: x, y, z, vx, vy, vz)" in capsys.readouterr().err
    pcd = tmp_path / "p.pcd"
    rows = "\n".join(
        " ".join(f"{v:.9g}" for v in (*p, *q, 7)) for p, q in zip(pts, vel, strict=True)
    )
    pcd.write_text(
        "VERSION .7\nFIELDS x y z vp_x vp_y vp_z intensity\nSIZE 4 4 4 4 4 4 4\n"
        f"TYPE F F F F F F F\nCOUNT 1 1 1 1 1 1 1\nPOINTS {len(pts)}\nDATA ascii\n{rows}\n"
    )
    assert cli.main(["airflow", "import", str(pcd), "--out", str(tmp_path / "c.nc")]) == 0
    assert "ignored the PCD field intensity" in capsys.readouterr().err
    # every column used: no note
    plain = _csv(
        tmp_path / "d.csv",
        ["x", "y", "z", "u", "v", "w"],
        [[*p, *q] for p, q in zip(pts, vel, strict=True)],
    )
    assert cli.main(["airflow", "import", plain, "--out", str(tmp_path / "d.nc")]) == 0
    assert capsys.readouterr().err == ""


def test_a_force_table_named_on_the_command_line_names_its_unknown_column(tmp_path, capsys):
    table = tmp_path / "t.csv"
    table.write_text("valve_position_cm,reading_g,temperature_C\n0,1.9,21\n2.5,1,21\n5,0,21\n")
    line = _one_error(["fit-thruster", str(table)], capsys)
    assert "column 3 ('temperature_C') of the header is not a column of the table" in line
    line = _one_error(["fit-air-system", "--table", str(table)], capsys)
    assert line.startswith("error: --table: ") and "'temperature_C'" in line
