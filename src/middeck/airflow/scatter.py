"""``middeck airflow import``: scattered velocity samples onto a regular grid.

Inputs, one file per time step (or one CSV with a time column)
--------------------------------------------------------------
* PCD v0.7 ASCII point clouds, as JAXA's Int-Ball2 simulator ships its JEM CFD field
  (``FIELDS x y z vp_x vp_y vp_z``, ``DATA ascii``, one file per 0.1 s named by the time in
  milliseconds, e.g. ``jpm_airflow_00000100.pcd``);
* whitespace-separated text, six numbers a line ``x y z vx vy vz`` (``#`` starts a comment);
* CSV with a header naming ``x, y, z`` and ``vx, vy, vz`` (or ``u, v, w``), and optionally
  ``t`` or ``time`` [s] to hold several time steps in one file.

Positions are in the source's own frame G (the scenario places G in the cabin), in metres
unless told otherwise; velocities in m/s unless told otherwise.

Gridding [scipy]
    ``linear`` (default): :class:`scipy.interpolate.LinearNDInterpolator` on the Delaunay
    triangulation of the points (built once when every step has the same points); ``nearest``:
    :class:`scipy.interpolate.NearestNDInterpolator`; ``rbf``:
    :class:`scipy.interpolate.RBFInterpolator` (thin-plate spline, 64 neighbours). Nodes outside
    the points' convex hull take the nearest sample (``fill = "nearest"``) or zero.

Verification reported with every import
    The coverage (nodes inside the hull, and within one grid spacing of a sample) and the error
    at held-out points: a share of the samples of up to three steps is left out, the grid is
    built from the rest, and the grid's trilinear value at the left-out points (what a run sees)
    is compared with their samples.
"""

from __future__ import annotations

import csv
import math
import re
import time
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path

import numpy as np

from .field import (
    MAX_FIELD_COORD_M,
    MAX_FIELD_SPEED_M_S,
    MAX_FIELD_TIME_S,
    AirflowError,
    field_attrs,
    write_field,
)

LENGTH_FACTORS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
SPEED_FACTORS = {"m/s": 1.0, "cm/s": 0.01, "mm/s": 0.001, "ft/min": 0.3048 / 60.0, "ft/s": 0.3048}
METHODS = ("linear", "nearest", "rbf")
FILLS = ("nearest", "zero")
IMPORT_BYTES_PER_NODE = 80
"""[bytes] memory an import takes per grid node, estimated before anything is allocated: one
step's gridded float64 velocities (24), the held-out check's grid of them (24), the hull masks,
the conversion while writing. Measured (peak resident memory over the imports' own): 60 bytes a
node at 8e6 nodes, 67 at 1e6 (linear and nearest)."""
IMPORT_CHUNK_BYTES = 250_000_000
"""[bytes] memory of the chunk of nodes in flight, added to the estimate: the rbf's neighbour
lists for :data:`NODE_CHUNK` nodes took 170 MB (measured), the other methods far less."""
MAX_IMPORT_BYTES = 4_000_000_000
"""[bytes] the most memory an import may take (4 GB), whatever the machine has."""
MAX_GRID_NODES = (MAX_IMPORT_BYTES - IMPORT_CHUNK_BYTES) // IMPORT_BYTES_PER_NODE
"""Largest grid ``airflow import`` makes: 46.9 million nodes (4 GB); fewer when the machine has
less memory available (:func:`check_grid_memory`)."""
NODE_CHUNK = 1 << 16
"""Grid nodes evaluated at a time (an rbf chunk of 64 neighbours each takes about 70 MB)."""
_VELOCITY_NAMES = (("vx", "vy", "vz"), ("u", "v", "w"), ("vp_x", "vp_y", "vp_z"))
_TIME_NAMES = ("t", "time")


@dataclass
class Samples:
    """One time step of scattered samples."""

    points: np.ndarray  # (N, 3) [m]
    velocity: np.ndarray  # (N, 3) [m/s]
    time: float | None  # [s] from the file (CSV time column), else None
    source: str  # file name, and line range, for messages
    lines: np.ndarray | None = None  # (N,) the line of each sample in its file


def _number_rows(path, rows, ncol, what):
    """Parse (line number, tokens) rows of ncol numbers each into an (N, ncol) array."""
    for lineno, toks in rows:
        if len(toks) != ncol:
            raise AirflowError(
                f"{path} line {lineno}: expected {ncol} numbers ({what}), found {len(toks)}"
            )
    flat = [t for _, toks in rows for t in toks]
    try:
        arr = np.array(flat, dtype=float).reshape(-1, ncol)
    except ValueError:
        for lineno, toks in rows:
            for t in toks:
                try:
                    float(t)
                except ValueError:
                    raise AirflowError(f"{path} line {lineno}: {t!r} is not a number") from None
        raise
    bad = ~np.all(np.isfinite(arr), axis=-1)
    if bad.any():
        i = int(np.argmax(bad))
        raise AirflowError(
            f"{path} line {rows[i][0]}: not a finite number ({' '.join(rows[i][1])})"
        )
    return arr


MAX_SAMPLE_FILE_BYTES = 1_000_000_000
"""[bytes] the largest sample file ``airflow import`` reads (1 GB: some 20 million samples of
text; the parsed samples take about as much memory again)."""


def _read_text(path: Path) -> str:
    from ..io.read import ReadError, read_text

    try:
        return read_text(path, "sample file", limit=MAX_SAMPLE_FILE_BYTES)
    except ReadError as exc:
        raise AirflowError(f"{path}: {exc}") from None


def _velocity_columns(path, names: list[str]) -> tuple[list[int], list[int]]:
    low = [n.strip().lower() for n in names]
    for a in ("x", "y", "z"):
        if a not in low:
            raise AirflowError(f"{path}: no column {a!r} (need x, y, z and vx, vy, vz or u, v, w)")
    pos = [low.index(a) for a in ("x", "y", "z")]
    for cand in _VELOCITY_NAMES:
        if all(c in low for c in cand):
            return pos, [low.index(c) for c in cand]
    raise AirflowError(f"{path}: no velocity columns (vx, vy, vz or u, v, w) in {names}")


def _ignored(path, names: list[str], used: list[int], what: str) -> str | None:
    """A note naming the columns (or PCD fields) the import does not use, or None."""
    left = [n.strip() or f"(unnamed column {i + 1})" for i, n in enumerate(names) if i not in used]
    if not left:
        return None
    what = what if len(left) == 1 else what + "s"
    return (
        f"{path}: ignored the {what} {', '.join(left)} (used: "
        f"{', '.join(names[i].strip() for i in used)})"
    )


def read_pcd(path: Path) -> tuple[Samples, str | None]:
    """A PCD v0.7 ASCII point cloud with x y z and three velocity fields.

    Returns ``(samples, note)``: the note names the fields not used (None if every one is).
    """
    text = _read_text(path)
    lines = text.splitlines()
    header: dict[str, list[str]] = {}
    data_at = None
    for i, line in enumerate(lines):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        key, *rest = s.split()
        header[key.upper()] = rest
        if key.upper() == "DATA":
            data_at = i + 1
            break
    if data_at is None or "FIELDS" not in header:
        raise AirflowError(f"{path}: not a PCD file (no FIELDS and DATA header lines)")
    if [d.lower() for d in header["DATA"]] != ["ascii"]:
        raise AirflowError(
            f"{path}: PCD DATA {' '.join(header['DATA'])} is not supported; save it as ascii"
        )
    fields = header["FIELDS"]
    pos, vel = _velocity_columns(path, fields)
    rows = [
        (i + 1, ln.split())
        for i, ln in enumerate(lines[data_at:], start=data_at)
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    arr = _number_rows(path, rows, len(fields), " ".join(fields))
    declared = header.get("POINTS")
    if declared and declared[0].isdigit() and int(declared[0]) != arr.shape[0]:
        raise AirflowError(
            f"{path}: the header declares POINTS {declared[0]} but {arr.shape[0]} data lines follow"
        )
    s = Samples(arr[:, pos], arr[:, vel], None, str(path), np.array([r[0] for r in rows]))
    return s, _ignored(path, fields, pos + vel, "PCD field")


def read_xyz(path: Path) -> Samples:
    """Whitespace-separated ``x y z vx vy vz`` lines; ``#`` comments and blank lines skipped."""
    text = _read_text(path)
    rows = []
    for i, ln in enumerate(text.splitlines(), start=1):
        s = ln.split("#", 1)[0].strip()
        if s:
            rows.append((i, s.split()))
    arr = _number_rows(path, rows, 6, "x y z vx vy vz")
    return Samples(arr[:, :3], arr[:, 3:], None, str(path), np.array([r[0] for r in rows]))


def read_csv(path: Path) -> tuple[list[Samples], str | None]:
    """A CSV with a header; a ``t`` or ``time`` column splits it into time steps.

    Returns ``(steps, note)``: the note names the columns not used (None if every one is).
    """
    text = _read_text(path)
    reader = csv.reader(text.splitlines())
    rows = []
    header = None
    for i, rec in enumerate(reader, start=1):
        if not rec or not "".join(rec).strip() or rec[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = rec
            continue
        rows.append((i, [c.strip() for c in rec]))
    if header is None:
        raise AirflowError(f"{path}: empty CSV (no header line)")
    pos, vel = _velocity_columns(path, header)
    low = [h.strip().lower() for h in header]
    tcol = next((low.index(n) for n in _TIME_NAMES if n in low), None)
    arr = _number_rows(path, rows, len(header), ", ".join(h.strip() for h in header))
    lines = np.array([r[0] for r in rows], dtype=np.int64)
    note = _ignored(path, header, pos + vel + ([] if tcol is None else [tcol]), "column")
    if tcol is None:
        return [Samples(arr[:, pos], arr[:, vel], None, str(path), lines)], note
    out = []
    for t in np.unique(arr[:, tcol]):
        m = arr[:, tcol] == t
        out.append(
            Samples(arr[m][:, pos], arr[m][:, vel], float(t), f"{path} at t = {t:g} s", lines[m])
        )
    return out, note


def read_samples(path: str | Path, notes: list[str] | None = None) -> list[Samples]:
    """The time steps in one file, by its suffix: ``.pcd``, ``.csv`` or text.

    ``notes``, if given, receives one line per file naming the columns (CSV) or PCD fields that
    were not used (anything but x, y, z, the velocity's three and a CSV's time column).
    """
    path = Path(path)
    if not path.exists():
        raise AirflowError(f"{path}: no such file")
    suffix = path.suffix.lower()
    note = None
    if suffix == ".pcd":
        sample, note = read_pcd(path)
        steps = [sample]
    elif suffix == ".csv":
        steps, note = read_csv(path)
    else:
        steps = [read_xyz(path)]
    if note and notes is not None:
        notes.append(note)
    return steps


def _natural_key(p: Path):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.name)]


def _name_time(p: Path, unit: str) -> float:
    nums = re.findall(r"\d+", p.stem)
    if not nums:
        raise AirflowError(f"{p}: no number in the file name to take the time from")
    t = float(int(nums[-1])) * (1e-3 if unit == "ms" else 1.0)  # at most 255 digits: finite
    if not abs(t) <= MAX_FIELD_TIME_S:
        raise AirflowError(
            f"{p}: the time {t:g} s from the name is beyond {MAX_FIELD_TIME_S:g} s, the bound "
            "for a field's times"
        )
    return t


@dataclass
class Grid:
    """A regular grid of the field frame G."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray

    @property
    def shape(self):
        return (self.x.size, self.y.size, self.z.size)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def spacing(self):
        return np.array([(c[-1] - c[0]) / (c.size - 1) for c in (self.x, self.y, self.z)])

    def nodes(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """(stop - start, 3) [m] positions of the nodes ``start .. stop - 1`` (x slowest)."""
        stop = self.size if stop is None else stop
        i, j, k = np.unravel_index(np.arange(start, stop), self.shape)
        return np.stack([self.x[i], self.y[j], self.z[k]], axis=-1)

    def chunks(self):
        """``(start, stop)`` ranges of at most :data:`NODE_CHUNK` nodes covering the grid."""
        for a in range(0, self.size, NODE_CHUNK):
            yield a, min(a + NODE_CHUNK, self.size)


def available_memory() -> int | None:
    """[bytes] the memory the system can give without swapping (``MemAvailable``), or None."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_grid_memory(shape, spacing: float | None = None) -> None:
    """Refuse a grid whose import would take more memory than allowed, before allocating it.

    The estimate is :data:`IMPORT_BYTES_PER_NODE` per node and :data:`IMPORT_CHUNK_BYTES`; the
    limit the smaller of :data:`MAX_IMPORT_BYTES` and 80 % of the memory the system has available
    now (``MemAvailable``).
    """
    nodes = math.prod(int(n) for n in shape)
    need = nodes * IMPORT_BYTES_PER_NODE + IMPORT_CHUNK_BYTES
    limit, why = MAX_IMPORT_BYTES, f"the limit of {MAX_IMPORT_BYTES / 1e9:g} GB"
    avail = available_memory()
    if avail is not None and 0.8 * avail < limit:
        limit, why = int(0.8 * avail), f"80 % of the {avail / 1e9:.3g} GB this machine has free"
    if need > limit:
        grid = " x ".join(str(int(n)) for n in shape)
        how = f"--spacing {spacing:g} m gives " if spacing is not None else ""
        raise AirflowError(
            f"{how}a grid of {grid} = {nodes} nodes, which needs about {need / 1e9:.3g} GB to "
            f"import ({IMPORT_BYTES_PER_NODE} bytes a node and {IMPORT_CHUNK_BYTES / 1e6:g} MB), "
            f"more than {why} (at most "
            f"{max(0, limit - IMPORT_CHUNK_BYTES) // IMPORT_BYTES_PER_NODE} nodes); choose a "
            "larger --spacing"
        )


def make_grid(points: np.ndarray, spacing: float | None, bounds=None) -> Grid:
    """The grid over ``bounds`` ((3, 2) [m], default the points' box) at about ``spacing`` [m].

    The default spacing is the median distance from a sample to its nearest other position (a
    duplicated sample is one position). Each axis gets ``round(extent / spacing) + 1`` nodes (at
    least 2) spanning the whole extent. A grid whose import would not fit in memory is refused
    before it is made (:func:`check_grid_memory`).
    """
    from scipy.spatial import cKDTree

    if spacing is None:
        unique = np.unique(points, axis=0)
        if unique.shape[0] < 2:
            raise AirflowError("every sample is at the same position; cannot choose a spacing")
        d, _ = cKDTree(unique).query(unique, k=2)
        spacing = float(np.median(d[:, 1]))
    b = np.stack([points.min(axis=0), points.max(axis=0)], axis=-1) if bounds is None else bounds
    b = np.asarray(b, dtype=float)
    counts = []
    for a in range(3):
        lo, hi = b[a]
        if not hi > lo:
            raise AirflowError(
                f"the samples do not span the {'xyz'[a]} axis ({lo:g} .. {hi:g} m); a field needs "
                "a 3-D box"
            )
        counts.append(max(2, int(round(min((hi - lo) / spacing, 1e15))) + 1))
    check_grid_memory(counts, spacing)
    return Grid(*(np.linspace(b[a][0], b[a][1], counts[a]) for a in range(3)))


class _Gridder:
    """Scattered samples to grid nodes, reusing the triangulation while the points stay put.

    The nodes are evaluated :data:`NODE_CHUNK` at a time, so that no method holds more than one
    chunk's temporaries (the rbf's neighbour lists, the linear method's barycentric weights).
    """

    def __init__(self, grid: Grid, method: str, fill: str):
        self.grid = grid
        self.method = method
        self.fill = fill
        self._points = None
        self._tri = None
        self._tree = None
        self.inside = None

    def _geometry(self, points):
        from scipy.spatial import Delaunay, QhullError, cKDTree

        if self._points is not None and np.array_equal(points, self._points):
            return
        try:
            self._tri = Delaunay(points)
        except QhullError:
            raise AirflowError(
                "the samples are flat or degenerate (all in one plane or line): no 3-D hull"
            ) from None
        self._tree = cKDTree(points)
        self._points = points.copy()
        inside = np.empty(self.grid.size, dtype=bool)
        for a, b in self.grid.chunks():
            inside[a:b] = self._tri.find_simplex(self.grid.nodes(a, b)) >= 0
        self.inside = inside

    def __call__(self, points, velocity) -> np.ndarray:
        from scipy.interpolate import LinearNDInterpolator, RBFInterpolator

        self._geometry(points)
        if self.method == "linear":
            f = LinearNDInterpolator(self._tri, velocity)
        elif self.method == "nearest":

            def f(q):
                return velocity[self._tree.query(q)[1]]

        else:
            k = min(64, points.shape[0])
            f = RBFInterpolator(points, velocity, neighbors=k, kernel="thin_plate_spline")
        out = np.empty((self.grid.size, 3))
        for a, b in self.grid.chunks():
            q = self.grid.nodes(a, b)
            o = np.asarray(f(q), dtype=float)
            # off the hull (and wherever the linear interpolant found no simplex: its tolerance is
            # not find_simplex's)
            far = ~self.inside[a:b] | np.isnan(o).any(axis=-1)
            if self.fill == "zero":
                o[far] = 0.0
            elif far.any():
                o[far] = velocity[self._tree.query(q[far])[1]]
            out[a:b] = o
        return out.reshape(self.grid.shape + (3,))


class _Holdout:
    """The held-out check: the grid built without a share of the samples, at those samples.

    One draw of held-out samples per set of sample positions, so that steps with the same points
    share the triangulation of the kept ones. Held-out samples outside the grid's box (samples
    that moved out of the first step's box) are not compared: the field says nothing there.
    """

    def __init__(self, grid: Grid, method: str, fill: str, share: float, rng):
        self.grid, self.share, self.rng = grid, share, rng
        self.gridder = _Gridder(grid, method, fill)
        self._points = None
        self._held = None

    def __call__(self, samples: Samples):
        """(RMS error, max error, RMS speed, held-out count), or None for too few samples."""
        from scipy.interpolate import RegularGridInterpolator

        n = samples.points.shape[0]
        k = int(round(self.share * n))
        if k < 1 or n - k < 8:
            return None
        if self._points is None or not np.array_equal(samples.points, self._points):
            self._points = samples.points.copy()
            self._held = self.rng.choice(n, size=k, replace=False)
        held = self._held
        keep = np.setdiff1d(np.arange(n), held)
        grid = self.grid
        lo = np.array([grid.x[0], grid.y[0], grid.z[0]])
        hi = np.array([grid.x[-1], grid.y[-1], grid.z[-1]])
        held = held[np.all((samples.points[held] >= lo) & (samples.points[held] <= hi), axis=-1)]
        if held.size == 0:
            return None
        field = self.gridder(samples.points[keep], samples.velocity[keep])
        interp = RegularGridInterpolator((grid.x, grid.y, grid.z), field, method="linear")
        err = np.linalg.norm(interp(samples.points[held]) - samples.velocity[held], axis=-1)
        speed = np.linalg.norm(samples.velocity[held], axis=-1)
        return math.sqrt(np.mean(err**2)), float(err.max()), math.sqrt(np.mean(speed**2)), held.size


@dataclass
class ImportReport:
    """What :func:`import_points` did, for the command's printout and the tests."""

    n_steps: int
    n_points: int
    grid: Grid
    times: np.ndarray | None
    coverage_hull: float  # share of nodes inside the first step's convex hull
    coverage_near: float  # share of nodes within one spacing of a sample
    holdout_rms: float | None  # [m/s]
    holdout_max: float | None  # [m/s]
    holdout_speed_rms: float | None  # [m/s]
    holdout_count: int
    holdout_steps: list[int]
    out: Path
    notes: list[str] = dataclass_field(default_factory=list)  # what was ignored or merged

    def text(self) -> str:
        g = self.grid
        nx, ny, nz = g.shape
        h = g.spacing
        lines = [
            f"imported {self.n_steps} step{'s' * (self.n_steps != 1)} of {self.n_points} points "
            f"onto {nx} x {ny} x {nz} nodes, spacing {h[0]:.4g} x {h[1]:.4g} x {h[2]:.4g} m",
            "  extent      "
            + ", ".join(
                f"{a} {c[0]:.4g} .. {c[-1]:.4g} m"
                for a, c in zip("xyz", (g.x, g.y, g.z), strict=True)
            ),
        ]
        if self.times is None:
            lines.append("  time        steady")
        elif self.times.size == 1:
            lines.append(f"  time        one step at {self.times[0]:g} s (steady)")
        else:
            dt = (self.times[-1] - self.times[0]) / (self.times.size - 1)
            lines.append(
                f"  time        {self.times[0]:g} .. {self.times[-1]:g} s every {dt:.6g} s"
            )
        lines.append(
            f"  coverage    {100 * self.coverage_hull:.1f} % of nodes inside the samples' convex "
            f"hull, {100 * self.coverage_near:.1f} % within one spacing of a sample"
        )
        if self.holdout_rms is None:
            lines.append("  held out    none (--holdout 0, or too few samples)")
        else:
            rel = self.holdout_rms / self.holdout_speed_rms if self.holdout_speed_rms else math.nan
            lines.append(
                f"  held out    {self.holdout_count} samples per step at steps "
                f"{', '.join(map(str, self.holdout_steps))}: trilinear grid error rms "
                f"{self.holdout_rms:.3g} m/s ({100 * rel:.1f} % of their rms speed "
                f"{self.holdout_speed_rms:.3g} m/s), max {self.holdout_max:.3g} m/s"
            )
        lines.append(f"  wrote       {self.out}")
        return "\n".join(lines)


def _check_samples(s: Samples, notes: list[str]) -> Samples:
    """Refuse samples a cabin cannot hold; merge exact duplicates (with a note).

    Positions beyond +-:data:`MAX_FIELD_COORD_M` and speeds beyond :data:`MAX_FIELD_SPEED_M_S`
    are refused, naming the line. Two samples at one position with different velocities are
    refused (no interpolation can honour both); repeated identical samples are kept once.
    """

    def line(i):
        return f"line {int(s.lines[i])}" if s.lines is not None else f"sample {i + 1}"

    far = ~np.all(np.abs(s.points) <= MAX_FIELD_COORD_M, axis=-1)
    if far.any():
        i = int(np.argmax(far))
        raise AirflowError(
            f"{s.source} {line(i)}: the position ({', '.join(f'{v:g}' for v in s.points[i])}) m "
            f"is beyond +-{MAX_FIELD_COORD_M:g} m, the bound for a cabin field (check "
            "--length-unit)"
        )
    speed = np.linalg.norm(s.velocity, axis=-1)
    fast = ~(speed <= MAX_FIELD_SPEED_M_S)
    if fast.any():
        i = int(np.argmax(fast))
        raise AirflowError(
            f"{s.source} {line(i)}: a speed of {speed[i]:.4g} m/s, beyond the "
            f"{MAX_FIELD_SPEED_M_S:g} m/s bound for cabin air (check --speed-unit)"
        )
    _, first, inverse = np.unique(s.points, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if first.size == s.points.shape[0]:
        return s
    differ = np.any(s.velocity != s.velocity[first[inverse]], axis=-1)
    if differ.any():
        i = int(np.argmax(differ))
        j = int(first[inverse[i]])
        raise AirflowError(
            f"{s.source} {line(j)} and {line(i)}: two samples at the same position "
            f"({', '.join(f'{v:g}' for v in s.points[i])}) m with different velocities; keep one"
        )
    keep = np.sort(first)
    notes.append(
        f"{s.source}: {s.points.shape[0] - keep.size} repeated samples (same position and "
        "velocity) taken once"
    )
    return Samples(
        s.points[keep],
        s.velocity[keep],
        s.time,
        s.source,
        None if s.lines is None else s.lines[keep],
    )


def _check_gridded(step: np.ndarray, k: int, method: str) -> np.ndarray:
    """Refuse a gridded step that is not finite or beyond the speed bound (rbf can overshoot)."""
    speed = np.sqrt(np.einsum("...i,...i->...", step, step))
    bad = ~(speed <= MAX_FIELD_SPEED_M_S)
    if bad.any():
        i, j, l = (int(a) for a in np.unravel_index(int(np.argmax(bad)), bad.shape))
        raise AirflowError(
            f"the gridded field (--method {method}) has a speed of {speed[i, j, l]:.4g} m/s at "
            f"time={k}, z={l}, y={j}, x={i}, beyond the {MAX_FIELD_SPEED_M_S:g} m/s bound for "
            "cabin air; try --method linear"
        )
    return step


PROGRESS_EVERY_S = 2.0
"""Seconds between :func:`import_points`' progress lines (the first and last step always)."""


def import_points(
    inputs,
    out,
    *,
    spacing: float | None = None,
    bounds=None,
    dt: float | None = None,
    t0: float = 0.0,
    time_from_name: str | None = None,
    method: str = "linear",
    fill: str = "nearest",
    holdout: float = 0.05,
    length_unit: str = "m",
    speed_unit: str = "m/s",
    seed: int = 0,
    dtype: str = "float32",
    title: str | None = None,
    progress=None,
    force: bool = False,
) -> ImportReport:
    """Grid scattered samples (one file per step, or a CSV with a time column) into a field file.

    Parameters
    ----------
    inputs : file paths or directories (every ``.pcd``, ``.csv``, ``.txt``, ``.dat`` or ``.xyz``
        file in them), taken in natural name order.
    out : the NetCDF file to write, a path or a :class:`middeck.io.outfile.OutputFile`: checked
        before any input is read, written whole under a lock, and an existing file replaced only
        with ``force`` and only if middeck wrote it (:func:`~middeck.airflow.field.
        written_by_middeck`); nothing is written, and no folder is left, on an error.
    spacing : [m] node spacing (default: the median nearest-neighbour distance).
    bounds : (3, 2) [m] grid box (default: the first step's samples' box).
    dt, t0 : [s] time step between files and the first time; or ``time_from_name`` ``"s"`` or
        ``"ms"``: the last number in each file name is its time (Int-Ball2: milliseconds).
    method, fill : see the module doc. ``holdout`` : share of samples left out for the error.
    length_unit, speed_unit : units of the inputs (converted to m and m/s).
    seed : a whole number >= 0, the held-out draw.
    progress : called with a line of progress as the steps are gridded (the first, the last, and
        one every :data:`PROGRESS_EVERY_S` seconds between), or None.
    force : replace an earlier field of middeck's at ``out``.

    Every sample is checked (a finite number, a position within +-:data:`MAX_FIELD_COORD_M`, a
    speed within :data:`MAX_FIELD_SPEED_M_S`; see :func:`_check_samples`), and so is every
    gridded step before it is written. Columns that are not used are named in the report's
    ``notes``.
    """
    from ..io.outfile import OutputFile
    from .field import written_by_middeck

    if method not in METHODS:
        raise AirflowError(f"--method: {method!r} (allowed: {', '.join(METHODS)})")
    if fill not in FILLS:
        raise AirflowError(f"--fill: {fill!r} (allowed: {', '.join(FILLS)})")
    if not 0.0 <= holdout < 0.5:
        raise AirflowError(f"--holdout: {holdout:g} (allowed: 0 <= share < 0.5)")
    if spacing is not None and not (math.isfinite(spacing) and spacing > 0):
        raise AirflowError(f"--spacing: must be a finite number > 0 (got {spacing:g})")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise AirflowError(f"--dt: must be a finite number > 0 (got {dt:g})")
    if not (math.isfinite(t0) and abs(t0) <= MAX_FIELD_TIME_S):
        raise AirflowError(
            f"--t0: must be a finite number within +-{MAX_FIELD_TIME_S:g} s (got {t0:g})"
        )
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise AirflowError(f"--seed: must be a whole number >= 0 (got {seed})")
    if isinstance(out, OutputFile):
        target = out
    else:
        if str(out).rstrip("/").lower().endswith(".zarr"):
            raise AirflowError(
                f"--out: {out}: airflow import writes NetCDF; name a .nc file (Zarr stores are "
                "read, not written)"
            )
        target = OutputFile(out, "an air field", written_by_middeck, force=force, option="--out")
    # the lock is held from here: a second writer of the same file is refused at once; on an
    # error the temporary and the folders made for it go
    with target as o:
        files = []
        for item in inputs:
            p = Path(item)
            if p.is_dir():
                try:
                    files += [
                        f
                        for f in p.iterdir()
                        if f.suffix.lower() in (".pcd", ".csv", ".txt", ".dat", ".xyz")
                    ]
                except OSError as exc:
                    raise AirflowError(f"{p}: cannot list the folder ({exc.strerror})") from None
            elif p.exists():  # a regular file, or refused by the bounded reader
                files.append(p)
            else:
                raise AirflowError(f"{p}: no such file or directory")
        files = sorted(set(files), key=_natural_key)
        if not files:
            raise AirflowError("no input files (.pcd, .csv, .txt, .dat or .xyz)")
        lf, sf = LENGTH_FACTORS[length_unit], SPEED_FACTORS[speed_unit]
        notes: list[str] = []

        def steps_of(f):
            for s in read_samples(f, notes):
                if s.points.shape[0] < 4:
                    raise AirflowError(f"{s.source}: {s.points.shape[0]} samples (at least 4)")
                s.points = s.points * lf
                s.velocity = s.velocity * sf
                yield _check_samples(s, notes)

        first = list(steps_of(files[0]))
        in_file_times = first[0].time is not None
        if in_file_times and len(files) > 1:
            raise AirflowError("a CSV with a time column must be the only input")
        n_steps = len(first) if in_file_times else len(files)
        times = _times(files, first, n_steps, dt, t0, time_from_name, in_file_times)
        grid = make_grid(first[0].points, spacing, bounds)
        gridder = _Gridder(grid, method, fill)
        gridder._geometry(first[0].points)
        coverage_hull = float(np.mean(gridder.inside))
        from scipy.spatial import cKDTree

        tree = cKDTree(first[0].points)
        near = 0
        for a, b in grid.chunks():
            d = tree.query(grid.nodes(a, b), distance_upper_bound=grid.spacing.max())[0]
            near += int(np.count_nonzero(np.isfinite(d)))
        del tree
        picks = sorted({0, n_steps // 2, n_steps - 1}) if holdout > 0 else []
        check = _Holdout(grid, method, fill, holdout, np.random.default_rng(seed))
        errors = []
        n_points = first[0].points.shape[0]

        tick = [time.monotonic()]

        def all_steps():
            for k, s in enumerate(first if in_file_times else _iter_files(files, first, steps_of)):
                now = time.monotonic()
                if progress and (k == 0 or now - tick[0] >= PROGRESS_EVERY_S or k == n_steps - 1):
                    tick[0] = now
                    progress(f"gridding step {k + 1} of {n_steps} ({n_points} samples each)")
                if k in picks:
                    e = check(s)
                    if e is not None:
                        errors.append((k, e))
                yield _check_gridded(gridder(s.points, s.velocity), k, method)

        src = ", ".join(f.name for f in files[:3])
        src += f" ... ({len(files)} files)" * (len(files) > 3)
        attrs = field_attrs(
            title or f"air velocity gridded from {files[0].name}",
            f"scattered samples from {src}",
            synthetic=False,
            history=f"middeck airflow import, method {method}, fill {fill}",
        )
        write_field(o.path, grid.x, grid.y, grid.z, times, all_steps(), attrs, dtype, atomic=False)
        with_errors = [e for _, e in errors]
        report = ImportReport(
            n_steps=n_steps,
            n_points=n_points,
            grid=grid,
            times=times,
            coverage_hull=coverage_hull,
            coverage_near=near / grid.size,
            holdout_rms=math.sqrt(np.mean([e[0] ** 2 for e in with_errors]))
            if with_errors
            else None,
            holdout_max=max(e[1] for e in with_errors) if with_errors else None,
            holdout_speed_rms=math.sqrt(np.mean([e[2] ** 2 for e in with_errors]))
            if with_errors
            else None,
            holdout_count=with_errors[0][3] if with_errors else 0,
            holdout_steps=[k for k, _ in errors],
            out=Path(target.raw),
            notes=notes,
        )
    return report


def _iter_files(files, first, steps_of):
    yield from first
    for f in files[1:]:
        yield from steps_of(f)


def _times(files, first, n_steps, dt, t0, time_from_name, in_file_times):
    """The field's times (None for one steady step), checked like a field file's."""
    if in_file_times:
        if dt is not None or time_from_name:
            raise AirflowError("the CSV's time column gives the times; drop --dt/--time-from-name")
        times = np.array([s.time for s in first])
    elif dt is not None and time_from_name is not None:
        raise AirflowError("give --dt or --time-from-name, not both")
    elif n_steps == 1 and dt is None and time_from_name is None:
        return None
    elif dt is None and time_from_name is None:
        raise AirflowError(
            f"{n_steps} input files: give the time step with --dt S or --time-from-name s|ms"
        )
    elif dt is not None:
        times = t0 + dt * np.arange(n_steps)
    else:
        times = np.array([_name_time(f, time_from_name) for f in files])
    if not np.all(np.abs(times) <= MAX_FIELD_TIME_S):
        i = int(np.argmax(~(np.abs(times) <= MAX_FIELD_TIME_S)))
        raise AirflowError(
            f"time {times[i]:g} s of step {i} is beyond +-{MAX_FIELD_TIME_S:g} s, the bound for a "
            "field's times"
        )
    if times.size < 2:
        return times
    d = np.diff(times)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0))
        raise AirflowError(
            f"times are not increasing: {times[i + 1]:g} s follows {times[i]:g} s (a --t0 so large "
            "that --dt is lost in its rounding gives this too)"
            if dt is not None
            else f"times are not increasing: {times[i + 1]:g} s follows {times[i]:g} s"
        )
    mean = (times[-1] - times[0]) / (times.size - 1)
    if np.max(np.abs(d - mean)) > 1e-6 * mean:
        i = int(np.argmax(np.abs(d - mean)))
        raise AirflowError(
            f"times are not evenly spaced ({d[i]:g} s step at step {i + 1}, mean {mean:g} s); a "
            "field needs one time step"
        )
    return times
