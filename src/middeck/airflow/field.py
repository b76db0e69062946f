"""The air-field file: a regular-grid velocity field in NetCDF (or Zarr), checked and read lazily.

Format (see docs/airflow.md)
----------------------------
* Coordinates ``x``, ``y``, ``z`` [m] of the field's own frame G, each 1-D, strictly increasing
  and evenly spaced, at least two nodes; an optional ``time`` [s], evenly spaced.
* Variables ``u``, ``v``, ``w`` [m/s], the air velocity along G's axes, floating point, with the
  dimensions ``(x, y, z)`` or ``(time, x, y, z)`` in any order (CF order ``(time, z, y, x)`` is
  what :func:`write_field` writes).
* ``units`` attributes on every coordinate and variable: ``m``, ``s`` (or ``seconds since ...``)
  and ``m s-1`` (or ``m/s``). ``Conventions = "CF-1.10"`` and a ``long_name`` per variable are
  written; CF has no standard name for air velocity in a cabin frame (its wind names refer to the
  Earth), so none is set.

:func:`open_field` checks the metadata and the coordinates without reading the velocities;
:func:`read_window` reads one block (a time range and a box of nodes) and checks that it is
finite; :func:`load_for_run` reads only the block a run can reach. A field of 1e6 nodes and 100
time steps is therefore usable in a run that touches a few of its steps and a part of its box.
"""

from __future__ import annotations

import contextlib
import math
import os
import stat
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

VELOCITY = ("u", "v", "w")
AXES = ("x", "y", "z")

LENGTH_UNITS = frozenset({"m", "meter", "meters", "metre", "metres"})
TIME_UNITS = frozenset({"s", "sec", "second", "seconds"})
SPEED_UNITS = frozenset({"m s-1", "m/s", "m s^-1", "m.s-1", "m s**-1", "meter second-1"})

MAX_NODES = 200_000_000
"""Largest number of nodes per time step a field may declare."""
MAX_TIMES = 10_000_000
"""Largest number of time steps a field may declare."""
SPACING_RTOL = 1e-4
"""Evenly spaced means every step within this share of the mean step (float32 coordinates pass)."""
MAX_FIELD_SPEED_M_S = 50.0
"""[m/s] the fastest air a field may hold, per velocity component and as a speed. Cabin air
moves at 0.08-0.2 m/s (ISS ventilation) and a diffuser's jet at a few m/s; the scenario's uniform
ventilation is bounded at 10 m/s (``middeck.scenario.schema.MAX_AIR_SPEED_M_S``). 50 m/s leaves
room for any jet a cabin CFD resolves, and refuses what is not air in a cabin: a NetCDF fill
value (9.97e36), a unit error of 1000, a corrupted value."""
MAX_FIELD_COORD_M = 1e4
"""[m] the largest node coordinate a field may have (10 km; the ISS is 109 m long)."""
MAX_FIELD_TIME_S = 1e10
"""[s] the largest field time (about 300 years)."""
NETCDF_DEFAULT_FILL = 9.969209968386869e36
"""NetCDF's default fill value for floating-point variables (``NC_FILL_FLOAT`` and
``NC_FILL_DOUBLE`` both read as this in float64): what a value never written reads as when the
variable has no ``_FillValue`` attribute."""


class AirflowError(ValueError):
    """A field or point-cloud file that cannot be used: one line, naming the file and the fault."""


@dataclass
class FieldInfo:
    """What :func:`open_field` learnt from a field's metadata; the velocities stay on disk.

    Use it as a context manager, or call :meth:`close`, to release the file.
    """

    path: Path
    x: np.ndarray  # (NX,) [m]
    y: np.ndarray  # (NY,) [m]
    z: np.ndarray  # (NZ,) [m]
    time: np.ndarray | None  # (T,) [s] or None for a steady field
    dtype: np.dtype
    attrs: dict[str, Any]
    dataset: Any = field(repr=False, default=None)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.x.size, self.y.size, self.z.size)

    @property
    def n_times(self) -> int:
        return 1 if self.time is None else self.time.size

    @property
    def origin(self) -> np.ndarray:
        """(3,) [m] the first node."""
        return np.array([self.x[0], self.y[0], self.z[0]])

    @property
    def spacing(self) -> np.ndarray:
        """(3,) [m] the mean node spacing per axis."""
        return np.array([(c[-1] - c[0]) / (c.size - 1) for c in (self.x, self.y, self.z)])

    @property
    def lo(self) -> np.ndarray:
        return self.origin

    @property
    def hi(self) -> np.ndarray:
        return np.array([self.x[-1], self.y[-1], self.z[-1]])

    @property
    def t_first(self) -> float:
        return 0.0 if self.time is None else float(self.time[0])

    @property
    def t_last(self) -> float:
        return 0.0 if self.time is None else float(self.time[-1])

    @property
    def dt(self) -> float:
        """[s] mean time step (0 for a steady field or a single step)."""
        if self.time is None or self.time.size < 2:
            return 0.0
        return (self.t_last - self.t_first) / (self.time.size - 1)

    @property
    def synthetic(self) -> bool:
        return str(self.attrs.get("synthetic", "")).lower() in ("true", "yes", "1")

    def close(self) -> None:
        if self.dataset is not None:
            self.dataset.close()
            self.dataset = None

    def __enter__(self) -> FieldInfo:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _fail(path, message: str) -> AirflowError:
    return AirflowError(f"{path}: {message}")


def _units_ok(units: str, allowed: frozenset[str], time: bool = False) -> bool:
    u = " ".join(str(units).strip().lower().split())
    if u in allowed:
        return True
    return time and u.split(" since ")[0] in TIME_UNITS and " since " in u


def _coordinate(path, ds, name: str, allowed: frozenset[str], minimum: int) -> np.ndarray:
    if name not in ds.variables:
        raise _fail(path, f"no coordinate {name!r} (a field needs x, y, z [m] and u, v, w [m/s])")
    var = ds.variables[name]
    if var.dims != (name,):
        raise _fail(path, f"coordinate {name} must be 1-D along its own dimension {name!r}")
    units = var.attrs.get("units")
    if units is None:
        raise _fail(path, f"coordinate {name} has no units attribute (allowed: {sorted(allowed)})")
    if not _units_ok(units, allowed, time=name == "time"):
        raise _fail(path, f"coordinate {name} has units {units!r} (allowed: {sorted(allowed)})")
    if not np.issubdtype(var.dtype, np.number):
        raise _fail(path, f"coordinate {name} is not numeric ({var.dtype})")
    c = np.asarray(var.values, dtype=float)
    if c.size < minimum:
        raise _fail(path, f"coordinate {name} has {c.size} values (at least {minimum})")
    if not np.all(np.isfinite(c)):
        raise _fail(path, f"coordinate {name} holds non-finite values")
    bound, unit = (MAX_FIELD_TIME_S, "s") if name == "time" else (MAX_FIELD_COORD_M, "m")
    if np.any(np.abs(c) > bound):
        i = int(np.argmax(np.abs(c) > bound))
        raise _fail(
            path,
            f"coordinate {name}[{i}] = {c[i]:g} {unit} is beyond +-{bound:g} {unit} (the bound for "
            f"a field's {'times' if name == 'time' else 'nodes'})",
        )
    if c.size > 1:
        d = np.diff(c)
        if np.any(d <= 0.0):
            i = int(np.argmax(d <= 0.0))
            raise _fail(
                path,
                f"coordinate {name} is not strictly increasing: {c[i + 1]:g} follows {c[i]:g} "
                f"at index {i + 1}",
            )
        mean = (c[-1] - c[0]) / (c.size - 1)
        worst = float(np.max(np.abs(d - mean)))
        if worst > SPACING_RTOL * mean:
            i = int(np.argmax(np.abs(d - mean)))
            raise _fail(
                path,
                f"coordinate {name} is not evenly spaced: step {d[i]:g} at index {i + 1}, mean "
                f"{mean:g} (a regular grid is required; re-grid with `middeck airflow import`)",
            )
    return c


ZARR_MARKERS = ("zarr.json", ".zgroup", ".zmetadata")
"""Files one of which the root of a Zarr store holds (v3, v2, v2 consolidated)."""


def _kind(st) -> str:
    mode = st.st_mode
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def check_field_path(path: str | Path) -> bool:
    """Check what a field's path names before anything opens it; True for a Zarr store.

    A field is a regular NetCDF file or a Zarr store: a folder holding ``zarr.json``,
    ``.zgroup`` or ``.zmetadata``, every entry of which (symbolic links followed, as the reader
    follows them) is a regular file or a folder. Nothing is opened for reading here: only
    ``stat`` and folder listings, so a FIFO, a device or a socket (which a reader would block on,
    or read without end) is refused by its kind, also inside a Zarr store.

    Raises
    ------
    AirflowError
        One line naming the path and what it is: missing, a FIFO, a device, a socket, a folder
        that is not a Zarr store, or a store holding such an entry.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise _fail(path, "no such file") from None
    except (OSError, ValueError) as exc:
        raise _fail(path, f"cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    if stat.S_ISREG(st.st_mode):
        return False
    allowed = "a field is a NetCDF file or a Zarr store folder"
    if not stat.S_ISDIR(st.st_mode):
        raise _fail(path, f"is {_kind(st)}, not a regular file ({allowed})")
    if not any(os.path.lexists(path / m) for m in ZARR_MARKERS):
        raise _fail(
            path,
            f"is a folder but not a Zarr store (no {', '.join(ZARR_MARKERS)} in it; {allowed})",
        )
    seen = {(st.st_dev, st.st_ino)}
    todo = [path]
    while todo:
        folder = todo.pop()
        try:
            names = sorted(os.listdir(folder))
        except OSError as exc:
            raise _fail(path, f"cannot list {folder} ({exc.strerror})") from None
        for name in names:
            entry = folder / name
            try:
                est = os.stat(entry)
            except OSError as exc:
                raise _fail(
                    path, f"the Zarr store's entry {entry.relative_to(path)} ({exc.strerror})"
                ) from None
            if stat.S_ISDIR(est.st_mode):
                if (est.st_dev, est.st_ino) not in seen:
                    seen.add((est.st_dev, est.st_ino))
                    todo.append(entry)
            elif not stat.S_ISREG(est.st_mode):
                raise _fail(
                    path,
                    f"the Zarr store's entry {entry.relative_to(path)} is {_kind(est)}; a store "
                    "holds only regular files and folders",
                )
    return True


def open_field(path: str | Path) -> FieldInfo:
    """Check a field's metadata and coordinates; the velocities are not read.

    Raises
    ------
    AirflowError
        One line naming the file and what is wrong: not a regular file or a Zarr store
        (:func:`check_field_path`), a missing or malformed coordinate (not 1-D, not increasing,
        not evenly spaced, fewer than two nodes, wrong units, beyond :data:`MAX_FIELD_COORD_M`
        or :data:`MAX_FIELD_TIME_S`), a missing velocity variable, wrong dimensions or units, a
        non-float type, or a declared size beyond :data:`MAX_NODES` nodes or :data:`MAX_TIMES`
        steps.
    """
    import xarray as xr

    path = Path(path)
    is_zarr = check_field_path(path)
    try:
        with warnings.catch_warnings():  # a Zarr store without consolidated metadata is fine
            warnings.filterwarnings("ignore", message=".*consolidated metadata", category=Warning)
            ds = xr.open_dataset(
                path,
                engine="zarr" if is_zarr else "netcdf4",
                decode_times=False,
                decode_timedelta=False,
                cache=False,
            )
    except Exception as exc:  # noqa: BLE001 - any reader failure is one line for the user
        kind = "Zarr store" if is_zarr else "NetCDF file"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise _fail(path, f"cannot be read as a {kind} ({first})") from None
    try:
        return _check(path, ds)
    except Exception:
        ds.close()
        raise


def _check(path: Path, ds) -> FieldInfo:
    x, y, z = (_coordinate(path, ds, a, LENGTH_UNITS, 2) for a in AXES)
    time = _coordinate(path, ds, "time", TIME_UNITS, 1) if "time" in ds.variables else None
    want = set(AXES) | ({"time"} if time is not None else set())
    dtype = None
    for name in VELOCITY:
        if name not in ds.data_vars:
            raise _fail(path, f"no variable {name!r} (a field needs u, v, w [m/s])")
        var = ds[name]
        if set(var.dims) != want or len(var.dims) != len(want):
            raise _fail(
                path,
                f"variable {name} has dimensions {var.dims}; expected {tuple(sorted(want))} in "
                "any order",
            )
        if not np.issubdtype(var.dtype, np.floating):
            raise _fail(path, f"variable {name} is {var.dtype}, not floating point")
        units = var.attrs.get("units")
        if units is None:
            raise _fail(path, f"variable {name} has no units attribute (allowed: 'm s-1', 'm/s')")
        if not _units_ok(units, SPEED_UNITS):
            raise _fail(path, f"variable {name} has units {units!r} (allowed: 'm s-1', 'm/s')")
        dtype = np.promote_types(dtype or var.dtype, var.dtype)
    nodes = x.size * y.size * z.size
    if nodes > MAX_NODES:
        raise _fail(path, f"{nodes} nodes per time step exceed the limit of {MAX_NODES}")
    if time is not None and time.size > MAX_TIMES:
        raise _fail(path, f"{time.size} time steps exceed the limit of {MAX_TIMES}")
    return FieldInfo(path, x, y, z, time, np.dtype(dtype), dict(ds.attrs), ds)


def read_window(info: FieldInfo, times: slice, ix: slice, iy: slice, iz: slice) -> np.ndarray:
    """Read one block of the field: (T, NX, NY, NZ, 3) float64 [m/s], checked.

    Only the block is read from the file (lazy indexing of the NetCDF or Zarr variable).
    ``times`` is ignored for a steady field (T = 1).

    Raises
    ------
    AirflowError
        A value that is NaN, infinite, the NetCDF default fill value (a value never written, in
        a variable without a ``_FillValue`` attribute) or beyond :data:`MAX_FIELD_SPEED_M_S`, or
        a speed beyond it: the message names the variable and the first bad value's index in the
        file's own dimension order, e.g. ``u[time=3, z=1, y=0, x=7]``.
    """
    ds = info.dataset
    sel = {"x": ix, "y": iy, "z": iz}
    order = ("x", "y", "z")
    if info.time is not None:
        sel["time"] = times
        order = ("time",) + order
    starts = {a: s.indices(n)[0] for a, s, n in zip(AXES, (ix, iy, iz), info.shape, strict=True)}
    starts["time"] = times.indices(info.time.size)[0] if info.time is not None else 0
    out = None
    for c, name in enumerate(VELOCITY):
        block = np.asarray(ds[name].isel(sel).transpose(*order).values)
        if info.time is None:
            block = block[None]
        if out is None:
            out = np.empty(block.shape + (3,))
        out[..., c] = block
        ok = np.abs(out[..., c]) <= MAX_FIELD_SPEED_M_S  # False for NaN too
        if not ok.all():
            at = np.unravel_index(int(np.argmax(~ok)), ok.shape)
            value = float(out[at + (c,)])
            raise _fail(info.path, f"{_where(info, name, at, starts)}: {_bad_value(value)}")
    speed2 = np.einsum("...i,...i->...", out, out)
    ok = speed2 <= MAX_FIELD_SPEED_M_S**2
    if not ok.all():
        at = np.unravel_index(int(np.argmax(~ok)), ok.shape)
        raise _fail(
            info.path,
            f"{_where(info, 'speed |(u, v, w)|', at, starts)}: {math.sqrt(speed2[at]):.4g} m/s, "
            f"beyond the {MAX_FIELD_SPEED_M_S:g} m/s bound for cabin air",
        )
    return out


def _bad_value(value: float) -> str:
    """Why a velocity component cannot be cabin air, in words."""
    if math.isnan(value):
        return "NaN (a missing value: a fill value the file marks with _FillValue reads as NaN)"
    if math.isinf(value):
        return f"{value:g} (infinite)"
    if abs(abs(value) - NETCDF_DEFAULT_FILL) <= 1e-6 * NETCDF_DEFAULT_FILL:
        return f"{value:.6g}, the NetCDF default fill value (a value never written); not a speed"
    return f"{value:.4g} m/s, beyond the {MAX_FIELD_SPEED_M_S:g} m/s bound for cabin air"


def _where(info: FieldInfo, name: str, at, starts: dict) -> str:
    """``u[time=3, z=1, y=0, x=7] (time 1.5 s, x 0.2 m, ...)``: a block position in the file.

    ``at`` is the position in the block (time, x, y, z); ``starts`` the block's first index per
    dimension. The index is given in the velocity variable's own dimension order.
    """
    k, i, j, l = (int(a) for a in at)
    index = {
        "time": starts["time"] + k,
        "x": starts["x"] + i,
        "y": starts["y"] + j,
        "z": starts["z"] + l,
    }
    var = name if name in VELOCITY else "u"
    dims = [d for d in info.dataset[var].dims if d in index]
    if info.time is None:
        dims = [d for d in dims if d != "time"]
    text = f"{name}[{', '.join(f'{d}={index[d]}' for d in dims)}]"
    coords = {"x": info.x, "y": info.y, "z": info.z, "time": info.time}
    shown = ", ".join(f"{d} {coords[d][index[d]]:.4g} {'s' if d == 'time' else 'm'}" for d in dims)
    return f"{text} ({shown})"


@dataclass(frozen=True)
class Window:
    """The block of a field a run needs: index ranges into the file's axes."""

    times: slice
    ix: slice
    iy: slice
    iz: slice

    def shape(self, info: FieldInfo) -> tuple[int, int, int, int]:
        nt = 1 if info.time is None else len(range(*self.times.indices(info.time.size)))
        return (nt,) + tuple(
            len(range(*s.indices(n)))
            for s, n in zip((self.ix, self.iy, self.iz), info.shape, strict=True)
        )

    def bytes(self, info: FieldInfo) -> int:
        """Bytes of the float64 (T, NX, NY, NZ, 3) array :func:`read_window` makes."""
        return 24 * math.prod(self.shape(info))


def _axis_range(lo: float, hi: float, c: np.ndarray) -> slice:
    h = (c[-1] - c[0]) / (c.size - 1)
    i0 = int(np.clip(math.floor((lo - c[0]) / h + 1e-9), 0, c.size - 2))
    i1 = int(np.clip(math.ceil((hi - c[0]) / h - 1e-9), i0 + 1, c.size - 1))
    return slice(i0, i1 + 1)


def run_window(
    info: FieldInfo,
    region_lo_C,
    region_hi_C,
    dcm_GC,
    r_GC_C,
    time_offset: float,
    duration: float,
    loop: bool,
) -> Window:
    """The nodes and time steps a run can reach.

    Parameters
    ----------
    region_lo_C, region_hi_C : (3,) [m] the box of C (relative to home) the shell points can
        reach: the cabin box grown by the shell's reach.
    dcm_GC : (3, 3) maps C to G. ``r_GC_C`` : (3,) [m] G's origin in C.
    time_offset : [s] field time at t = 0. ``duration`` : [s] run length.
    loop : the field is replayed past its end (a window that wraps loads every step).

    The box's eight corners are taken to G; their bounding box, widened to whole cells and
    clipped to the field, is the block (at least one cell per axis).
    """
    lo = np.asarray(region_lo_C, dtype=float)
    hi = np.asarray(region_hi_C, dtype=float)
    corners = np.array([[(lo, hi)[b][a] for a, b in enumerate(c)] for c in np.ndindex(2, 2, 2)])
    g = (corners - np.asarray(r_GC_C, dtype=float)) @ np.asarray(dcm_GC, dtype=float).T
    g_lo, g_hi = g.min(axis=0), g.max(axis=0)
    ix, iy, iz = (_axis_range(g_lo[a], g_hi[a], c) for a, c in enumerate((info.x, info.y, info.z)))
    if info.time is None or info.time.size == 1:
        return Window(slice(0, 1), ix, iy, iz)
    t0, t1, dt = info.t_first, info.t_last, info.dt
    span = t1 - t0
    a = time_offset
    if loop:
        if duration >= span:
            return Window(slice(0, info.time.size), ix, iy, iz)
        a = t0 + math.fmod(a - t0, span)
        if a < t0:
            a += span
        b = a + duration
        if b > t1:
            return Window(slice(0, info.time.size), ix, iy, iz)
    else:
        b = min(max(a + duration, t0), t1)
        a = min(max(a, t0), t1)
    k0 = int(np.clip(math.floor((a - t0) / dt + 1e-9), 0, info.time.size - 1))
    k1 = int(np.clip(math.ceil((b - t0) / dt - 1e-9), k0, info.time.size - 1))
    return Window(slice(k0, k1 + 1), ix, iy, iz)


@dataclass(frozen=True)
class LoadedField:
    """The block of a field a run loaded, with the whole field's extent and time span."""

    velocity_G: np.ndarray  # (T, NX, NY, NZ, 3) [m/s]
    origin_G: np.ndarray  # (3,) [m] first loaded node
    spacing_G: np.ndarray  # (3,) [m]
    lo_G: np.ndarray  # (3,) [m] whole field
    hi_G: np.ndarray  # (3,) [m]
    t_first: float  # [s] whole field
    t_last: float
    dt: float  # [s] 0 for a steady field
    t0_loaded: float  # [s] time of velocity_G[0]
    window: Window
    file_shape: tuple[int, int, int, int]  # (T, NX, NY, NZ) of the whole file


def load_for_run(
    path: str | Path,
    region_lo_C,
    region_hi_C,
    dcm_GC,
    r_GC_C,
    time_offset: float,
    duration: float,
    loop: bool,
    max_bytes: int,
) -> LoadedField:
    """Open a field, and read only the block a run can reach (:func:`run_window`).

    Raises :class:`AirflowError` when the file is malformed, the block is not finite, or the
    block would take more than ``max_bytes``.

    Blocks are kept in a small cache (:data:`CACHE_BYTES` in all), keyed by the file, its
    modification time and size, and the block: the runs of a batch or a report that reach the
    same block share one array, read once. The arrays are shared: do not write to them.
    """
    request = _request_key(
        path, region_lo_C, region_hi_C, dcm_GC, r_GC_C, time_offset, duration, loop, max_bytes
    )
    if request is not None and request in _REQUESTS:
        hit = _REQUESTS[request]
        if hit in _CACHE:  # the same file, unchanged, asked for the same block: no reopening
            _CACHE.move_to_end(hit)
            return _CACHE[hit]
    with open_field(path) as info:
        win = run_window(
            info, region_lo_C, region_hi_C, dcm_GC, r_GC_C, time_offset, duration, loop
        )
        need = win.bytes(info)
        if need > max_bytes:
            nt, nx, ny, nz = win.shape(info)
            raise _fail(
                info.path,
                f"the run needs {need / 1e6:.0f} MB of the field ({nt} time steps of {nx} x {ny} "
                f"x {nz} nodes), more than the {max_bytes / 1e6:.0f} MB allowed; shorten the run "
                "or raise max_memory_mb",
            )
        stat = info.path.stat()
        key = (
            str(info.path.resolve()),
            stat.st_mtime_ns,
            stat.st_size,
            *((s.start, s.stop) for s in (win.times, win.ix, win.iy, win.iz)),
        )
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
        vel = read_window(info, win.times, win.ix, win.iy, win.iz)
        k0 = win.times.start if info.time is not None else 0
        origin = np.array(
            [
                c[s.start]
                for c, s in zip((info.x, info.y, info.z), (win.ix, win.iy, win.iz), strict=True)
            ]
        )
        loaded = LoadedField(
            velocity_G=vel,
            origin_G=origin,
            spacing_G=info.spacing,
            lo_G=info.lo,
            hi_G=info.hi,
            t_first=info.t_first,
            t_last=info.t_last,
            dt=info.dt,
            t0_loaded=info.t_first + k0 * info.dt,
            window=win,
            file_shape=(info.n_times,) + info.shape,
        )
    if need <= CACHE_BYTES:
        _CACHE[key] = loaded
        if request is not None:
            _REQUESTS[request] = key
            while len(_REQUESTS) > 4096:
                _REQUESTS.pop(next(iter(_REQUESTS)))
        while sum(f.velocity_G.nbytes for f in _CACHE.values()) > CACHE_BYTES:
            _CACHE.popitem(last=False)
    return loaded


CACHE_BYTES = 512_000_000
"""Bytes of loaded blocks :func:`load_for_run` keeps for reuse (least recently used first out)."""
_CACHE: OrderedDict = OrderedDict()
_REQUESTS: dict = {}
"""A request of :func:`load_for_run` (the file's identity and the run's region) -> its key in
:data:`_CACHE`: the envelope search and the operating region ask for the same block thousands of
times, and reopening the file's metadata each time cost more than the rest of a screen point."""


def _request_key(
    path, region_lo_C, region_hi_C, dcm_GC, r_GC_C, time_offset, duration, loop, max_bytes
):
    """The identity of a request, from the file's ``stat`` (which opens nothing, so a special
    file cannot hang it), or None when the path is not a regular file or folder."""
    try:
        p = Path(path)
        st = os.stat(p)
    except (OSError, ValueError):
        return None
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        return None
    return (
        str(p.resolve()),
        st.st_ino,
        st.st_mtime_ns,
        st.st_ctime_ns,
        st.st_size,
        tuple(np.asarray(region_lo_C, dtype=float).tolist()),
        tuple(np.asarray(region_hi_C, dtype=float).tolist()),
        tuple(np.asarray(dcm_GC, dtype=float).ravel().tolist()),
        tuple(np.asarray(r_GC_C, dtype=float).tolist()),
        float(time_offset),
        float(duration),
        bool(loop),
        int(max_bytes),
    )


# --------------------------------------------------------------------------- writing
def field_attrs(title: str, source: str, synthetic: bool, **extra) -> dict[str, Any]:
    """Global attributes of a field file (CF-1.10)."""
    attrs = {
        "Conventions": "CF-1.10",
        "title": title,
        "source": source,
        "frame": "G, the field's own frame; disturbances.air_field.frame places it in the cabin "
        "frame C",
        "synthetic": "true" if synthetic else "false",
        "middeck_version": _version(),
    }
    attrs.update({k: v for k, v in extra.items() if v is not None})
    return attrs


def _version() -> str:
    from .._version import __version__

    return __version__


def written_by_middeck(path: str | Path) -> bool:
    """True for a field file middeck wrote (it carries a ``middeck_version`` attribute); False
    for anything else, including a file that cannot be read. ``--force`` replaces only such a
    file."""
    try:
        import netCDF4

        with netCDF4.Dataset(str(path)) as nc:
            return "middeck_version" in nc.ncattrs()
    except Exception:  # noqa: BLE001 - not a NetCDF file: not ours
        return False


def write_field(
    path: str | Path,
    x,
    y,
    z,
    time,
    steps,
    attrs: dict[str, Any],
    dtype: str = "float32",
    complevel: int = 4,
    atomic: bool = True,
) -> None:
    """Write a field as NetCDF-4 atomically, one time step at a time.

    Parameters
    ----------
    x, y, z : (NX,), (NY,), (NZ,) [m] evenly spaced, increasing node coordinates of G.
    time : (T,) [s] evenly spaced times, or None for a steady field (then ``steps`` has one item).
    steps : iterable of (NX, NY, NZ, 3) [m/s] arrays, one per time step (a generator streams).
    attrs : global attributes (:func:`field_attrs`).
    dtype : ``"float32"`` or ``"float64"`` for u, v, w.
    complevel : zlib level, 0 (none) to 9.
    atomic : write to a temporary beside ``path`` and rename it into place; False writes ``path``
        itself (the temporary of a :class:`middeck.io.outfile.OutputFile`, which does the rest).

    The variables are stored in CF order ``(time, z, y, x)``, compressed, in chunks of one time
    step and at most 64 nodes per axis, so that a block is read without its neighbours.
    """
    import netCDF4

    from ..io.atomic import atomic_path

    coords = [np.asarray(c, dtype=float) for c in (x, y, z)]
    nt = 1 if time is None else len(time)
    dims = ("z", "y", "x") if time is None else ("time", "z", "y", "x")
    chunks = tuple(min(c.size, 64) for c in coords[::-1])
    if time is not None:
        chunks = (1,) + chunks
    with atomic_path(path) if atomic else contextlib.nullcontext(Path(path)) as tmp:
        with netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
            nc.setncatts(attrs)
            if time is not None:
                nc.createDimension("time", nt)
                tv = nc.createVariable("time", "f8", ("time",))
                tv.setncatts({"units": "s", "long_name": "field time"})
                tv[:] = np.asarray(time, dtype=float)
            for name, c in zip(AXES, coords, strict=True):
                nc.createDimension(name, c.size)
                cv = nc.createVariable(name, "f8", (name,))
                cv.setncatts(
                    {
                        "units": "m",
                        "long_name": f"{name} coordinate in the field frame G",
                        "axis": name.upper(),
                    }
                )
                cv[:] = c
            out = []
            for name in VELOCITY:
                v = nc.createVariable(
                    name,
                    dtype,
                    dims,
                    zlib=complevel > 0,
                    complevel=complevel,
                    shuffle=complevel > 0,
                    chunksizes=chunks,
                )
                axis = {"u": "x", "v": "y", "w": "z"}[name]
                v.setncatts(
                    {
                        "units": "m s-1",
                        "long_name": f"air velocity along the {axis} axis of the field frame G",
                    }
                )
                out.append(v)
            k = -1
            for k, step in enumerate(steps):
                if k >= nt:
                    raise ValueError(f"more than the {nt} time steps declared")
                step = np.asarray(step)
                for c, v in enumerate(out):
                    block = np.transpose(step[..., c], (2, 1, 0))
                    if time is None:
                        v[:] = block
                    else:
                        v[k] = block
                del step, block  # the next step is made while this one would still be held
            if k != nt - 1:
                raise ValueError(f"{k + 1} time steps written, {nt} declared")


# --------------------------------------------------------------------------- show
def describe(path: str | Path, sample_limit: int = 2_000_000) -> str:
    """``middeck airflow show``: extent, spacing, time span and speed statistics of a field.

    The velocities are streamed one time step at a time (every value is checked finite);
    min, mean, RMS and max are exact, the median and the 95th percentile come from an even
    subsample of at most ``sample_limit`` speeds.
    """
    with open_field(path) as info:
        nx, ny, nz = info.shape
        nodes = nx * ny * nz
        nt = info.n_times
        stride = max(1, math.ceil(nodes * nt / sample_limit))
        total = 0
        s_min, s_max, s_sum, s_sq = math.inf, 0.0, 0.0, 0.0
        samples = []
        for k in range(nt):
            block = read_window(info, slice(k, k + 1), slice(None), slice(None), slice(None))
            speed = np.linalg.norm(block[0], axis=-1).ravel()
            s_min = min(s_min, float(speed.min()))
            s_max = max(s_max, float(speed.max()))
            s_sum += float(speed.sum())
            s_sq += float(np.dot(speed, speed))
            samples.append(speed[(k * nodes) % stride :: stride] if stride > 1 else speed)
            total += speed.size
        sample = np.concatenate(samples)
        median, p95 = np.percentile(sample, [50.0, 95.0])
        lines = [f"field {info.path}"]
        title = info.attrs.get("title")
        if title:
            lines[0] += f": {title}"
        if info.synthetic:
            lines.append(f"  SYNTHETIC   {info.attrs.get('source', 'synthetic data')}")
        elif info.attrs.get("source"):
            lines.append(f"  source      {info.attrs['source']}")
        lines.append(
            "  extent      "
            + ", ".join(
                f"{a} {lo:.4g} .. {hi:.4g} m"
                for a, lo, hi in zip(AXES, info.lo, info.hi, strict=True)
            )
            + " (frame G)"
        )
        h = info.spacing
        lines.append(
            f"  grid        {nx} x {ny} x {nz} = {nodes} nodes, spacing "
            f"{h[0]:.4g} x {h[1]:.4g} x {h[2]:.4g} m"
        )
        if info.time is None:
            lines.append("  time        steady (no time coordinate)")
        elif nt == 1:
            lines.append(f"  time        one step at {info.t_first:g} s (steady)")
        else:
            lines.append(
                f"  time        {nt} steps, {info.t_first:g} .. {info.t_last:g} s every "
                f"{info.dt:.6g} s"
            )
        note = f" (median and p95 from {sample.size} samples)" if stride > 1 else ""
        lines.append(
            f"  speed       min {s_min:.4g}, median {median:.4g}, mean {s_sum / total:.4g}, "
            f"rms {math.sqrt(s_sq / total):.4g}, p95 {p95:.4g}, max {s_max:.4g} m/s over "
            f"{total} node-steps{note}"
        )
        lines.append(f"  in memory   {24 * nodes * nt / 1e6:.3g} MB for the whole field (float64)")
        return "\n".join(lines)
