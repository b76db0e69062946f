"""The kernels' parameter bundles, each declared once as a table of fields.

A bundle is what one subsystem hands the compiled kernels: an immutable record of numbers and
arrays in SI. Each module here declares one subsystem's bundles as a tuple of :class:`Field`
(name, unit, shape, frame, meaning), and :func:`bundle` makes the record type from it (a
``collections.namedtuple``, which numba compiles to plain memory access). So the table is the one
place where a field's unit, shape and frame are stated: the kernels read fields by name, the
builders of :mod:`middeck.params` fill them by name, ``tests/test_architecture.py`` checks that
every field has a unit and every vector a frame suffix, and the speed issue's structure-of-arrays
layout is derived from the same tables.

This package is the bottom layer: it imports nothing of middeck's.

Units are SI (``"m"``, ``"N m"``, ``"kg m^2"``, ...), ``"1"`` for a dimensionless number, and
for what has no physical unit: ``"bool"``, ``"int"`` (a count, an index or an enumeration),
``"str"`` and ``"bundle"`` (a nested bundle).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

NONE = object()
"""Marks a field without a default."""

FRAMES = ("B", "C", "D", "G", "O", "I")
"""The frames of MODEL.md section 2 that a vector's name may end in: the host's body B, the
cabin C, the free-flyer's body D, an air field's G, the orbital frame O, the inertial frame I."""

NON_PHYSICAL = ("1", "bool", "int", "str", "bundle")


@dataclass(frozen=True)
class Field:
    """One field of a bundle.

    name : the field's name; a vector's ends in its frame (``r_home_B``, ``jet_axis_C``) or, for
        a direction-cosine matrix, starts with ``dcm_`` and names both frames.
    unit : its unit (see the module notes).
    shape : ``"()"`` for a scalar, else the array's shape in words (``"(3,)"``, ``"(J, 3)"``).
    meaning : one line.
    frame : the frame of a vector or tensor (None for anything else).
    default : the value when a builder leaves it out (:data:`NONE`: required).
    """

    name: str
    unit: str
    shape: str
    meaning: str
    frame: str | None = None
    default: object = NONE

    @property
    def is_vector(self) -> bool:
        """A 3-vector (or a list of them) or a 3 x 3 tensor: it has components in a frame."""
        return self.shape.replace(" ", "").endswith(",3)") or self.shape == "(3,)"


def bundle(
    name: str,
    fields: tuple[Field, ...],
    doc: str,
    module: str,
    *,
    frozen_dataclass: bool = False,
    methods: dict | None = None,
):
    """The record type of a bundle: a namedtuple with the fields in order and their defaults.

    Its docstring is ``doc`` followed by the field table; ``FIELDS`` holds the declarations.
    ``frozen_dataclass`` makes a frozen dataclass instead (for a bundle that only Python code
    reads, with ``methods``, a dict of extra attributes such as properties).
    """
    names = [f.name for f in fields]
    if len(set(names)) != len(names):
        raise ValueError(f"{name}: repeated field names")
    with_default = [f for f in fields if f.default is not NONE]
    if with_default and fields[-len(with_default) :] != tuple(with_default):
        raise ValueError(f"{name}: fields with defaults must come last")
    if frozen_dataclass:
        import dataclasses

        spec = [
            (f.name, object) if f.default is NONE else (f.name, object, f.default) for f in fields
        ]
        cls = dataclasses.make_dataclass(name, spec, frozen=True, namespace=methods or {})
    else:
        cls = collections.namedtuple(name, names, defaults=[f.default for f in with_default])
        for k, v in (methods or {}).items():
            setattr(cls, k, v)
    rows = "\n".join(
        f"    {f.name} : {f.shape} [{f.unit}]"
        + (f" in {f.frame}" if f.frame else "")
        + f" {f.meaning}"
        for f in fields
    )
    cls.__doc__ = f"{doc}\n\nFields\n------\n{rows}\n"
    cls.__module__ = module
    cls.FIELDS = fields
    return cls


def field_table(cls) -> list[tuple[str, str, str, str | None, str]]:
    """``(name, unit, shape, frame, meaning)`` of every field of a bundle type."""
    return [(f.name, f.unit, f.shape, f.frame, f.meaning) for f in cls.FIELDS]


def bundle_key(b) -> bytes:
    """A byte string equal for bundles with equal values (arrays by dtype, shape and bytes)."""
    import numpy as np

    parts = []
    for name in getattr(b, "_fields", None) or [f.name for f in b.FIELDS]:
        v = getattr(b, name)
        if isinstance(v, np.ndarray):  # shape and type too: equal bytes can differ in both
            parts.append(f"{v.dtype.str}{v.shape}".encode() + v.tobytes())
        elif hasattr(v, "FIELDS"):
            parts.append(b"(" + bundle_key(v) + b")")
        else:
            parts.append(repr(v).encode())
    return b"|".join(parts)


def all_bundles() -> list:
    """Every bundle type declared in this package."""
    from . import air_field, air_system, control, flyer, host, thrusters, wheels

    out = []
    for mod in (host, flyer, air_field, thrusters, air_system, control, wheels):
        out.extend(getattr(mod, n) for n in mod.__all__)
    return out
