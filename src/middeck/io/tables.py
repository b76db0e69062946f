"""CSV tables as arrays: a thruster's measured force table and the wheels' torque table.

Text in, numbers out: the columns and their units are checked here, the table's physics (a net
force that falls, times that increase) by the models that take it.
"""

from __future__ import annotations

import numpy as np

from ..core.constants import CM
from ..data.thesis import reading_to_newton

FORCE_TABLE_COLUMNS = ("valve_position_cm", "valve_position_m", "reading_g", "force_N")
"""The columns a CSV force table may have: one valve position and one force, in either unit."""


class UnknownColumn(ValueError):
    """A CSV table's header names a column the table does not have.

    ``index`` is the column's position (1-based) and ``name`` its header, so that the caller can
    choose whether to show the name (a file named on the command line) or only its position (a
    file named inside a scenario, whose content no message shows).
    """

    def __init__(self, index: int, name: str, allowed: str):
        self.index, self.name, self.allowed = index, name, allowed
        super().__init__(f"column {index} is not a force-table column (allowed: {allowed})")


def force_table_from_csv(lines) -> tuple[np.ndarray, np.ndarray]:
    """``(valve position (N,) [m], nozzle A's force (N,) [N])`` of a measured force table's CSV
    text (an iterable of lines, or one string).

    The header names the units: ``valve_position_cm`` or ``valve_position_m``, and ``reading_g``
    (scale grams, converted with g = 9.8 and the 1/2 reflection factor) or ``force_N``; exactly
    one of each, and no other column (:data:`FORCE_TABLE_COLUMNS`): a column that would be
    ignored raises :class:`UnknownColumn`, a row longer than the header ValueError. Raises
    ValueError for a table that is not one (``csv.Error`` for malformed CSV).
    """
    import csv

    if isinstance(lines, str):
        lines = lines.splitlines()
    reader = csv.DictReader(lines)
    rows = list(reader)
    if not rows:
        raise ValueError("the CSV force table is empty")
    cols = set(rows[0])
    header = list(reader.fieldnames or [])
    try:
        if "valve_position_cm" in cols and "valve_position_m" in cols:
            raise ValueError("the CSV has both valve_position_cm and valve_position_m; keep one")
        if "reading_g" in cols and "force_N" in cols:
            raise ValueError("the CSV has both reading_g and force_N; keep one")
        if "valve_position_cm" in cols:
            x = np.array([float(r["valve_position_cm"]) for r in rows]) * CM
        elif "valve_position_m" in cols:
            x = np.array([float(r["valve_position_m"]) for r in rows])
        else:
            raise ValueError("the CSV needs a valve_position_cm or valve_position_m column")
        if "reading_g" in cols:
            force = reading_to_newton([float(r["reading_g"]) for r in rows])
        elif "force_N" in cols:
            force = np.array([float(r["force_N"]) for r in rows])
        else:
            raise ValueError("the CSV needs a reading_g or force_N column")
    except (TypeError, KeyError) as exc:
        raise ValueError(f"malformed CSV row: {exc}") from None
    allowed = "valve_position_cm or valve_position_m, and reading_g or force_N"
    for i, name in enumerate(header, start=1):
        if name not in FORCE_TABLE_COLUMNS:
            raise UnknownColumn(i, name, allowed)
    for n, r in enumerate(rows, start=2):
        if r.get(None):  # values beyond the header's columns
            raise ValueError(
                f"row {n} has more values than the header has columns ({len(header)}: {allowed})"
            )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(force))):
        raise ValueError("the CSV holds a non-finite number")
    return x, force


def torque_table_from_csv(text: str) -> tuple[np.ndarray, list[str], np.ndarray]:
    """A torque table from CSV text: a ``time_s`` column [s] and one column [N m] per wheel,
    headed by the wheel's name.

    Returns ``(time (N,), names, torque (N, len(names)))``.
    """
    import csv

    rows = list(csv.DictReader(text.splitlines()))
    if not rows:
        raise ValueError("the CSV torque table is empty")
    cols = [c.strip() for c in rows[0] if c is not None]
    if "time_s" not in cols:
        raise ValueError("the CSV needs a time_s column")
    names = [c for c in cols if c != "time_s"]
    if not names:
        raise ValueError("the CSV needs one torque column per wheel, headed by its name")
    try:
        t = np.array([float(r["time_s"]) for r in rows])
        u = np.array([[float(r[n]) for n in names] for r in rows])
    except (TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"malformed CSV row: {exc}") from None
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
        raise ValueError("the CSV holds a non-finite number")
    if np.any(np.diff(t) <= 0):
        raise ValueError("the CSV times must increase strictly")
    return t, names, u
