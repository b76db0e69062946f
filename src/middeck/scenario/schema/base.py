"""Base types and checks of the scenario schema: strict numbers, frozen sections, helpers."""

from __future__ import annotations

import math
import unicodedata
from typing import Annotated

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Strict,
)

Float = Annotated[float, Strict()]
"""A number: TOML integers and floats, never booleans or strings."""
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]


def _printable(v: str) -> str:
    for c in v:
        if unicodedata.category(c) in ("Cc", "Cf", "Cs") and c != "\t":
            raise ValueError(f"text must hold no control characters (got U+{ord(c):04X})")
    return v


Text = Annotated[str, Strict(), AfterValidator(_printable)]
"""Text shown to people (names, sources): a string without control characters."""
Vec3 = tuple[Float, Float, Float]


class Section(BaseModel):
    """Base of every scenario section: frozen, no unknown keys, no NaN or infinity."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True
    )


MAX_DIRECTION_COMPONENT = 1e6
"""Largest component accepted in a direction (directions are normalised; give them near 1)."""


def _unit(v: Vec3, what: str = "direction") -> Vec3:
    """``v`` normalised; refused if it is too large or too small to normalise reliably."""
    big = max(abs(c) for c in v)
    if big > MAX_DIRECTION_COMPONENT:
        raise ValueError(
            f"{what} components must be within +-{MAX_DIRECTION_COMPONENT:g} (a direction is "
            f"normalised: give components near 1) (got {_vec(v)})"
        )
    n = math.hypot(*v)
    if not n >= 1e-12:
        raise ValueError(f"{what} must be a non-zero vector (its length is {n:g} < 1e-12)")
    u = tuple(c / n for c in v)
    if not all(math.isfinite(c) for c in u) or abs(math.hypot(*u) - 1.0) > 1e-12:
        raise ValueError(f"{what} does not normalise to a unit vector (got {_vec(v)})")
    return u


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(c):.6g}" for c in v) + ")"


def _bounded(v, limit: float, unit: str, what: str):
    """Refuse a vector with a component beyond +-limit."""
    if max(abs(c) for c in v) > limit:
        raise ValueError(f"{what} components must be within +-{limit:g} {unit} (got {_vec(v)})")
    return v


def _plausible(value: float, lo: float, hi: float, unit: str, what: str) -> float:
    """Refuse a value outside the range any real ``what`` has."""
    if not lo <= value <= hi:
        raise ValueError(
            f"{value:g} {unit} is not a plausible {what}: allowed {lo:g} to {hi:g} {unit}"
        )
    return value


def _inertia_matrix(value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    return np.diag(a) if a.shape == (3,) else a


TRIANGLE_RTOL = 1e-6
"""Relative tolerance of the triangle inequality on principal moments."""


def _check_inertia(value, lo: float, hi: float, what: str):
    """Shape, symmetry, positive definiteness and a plausible range of the principal moments."""
    a = np.asarray(value, dtype=float)
    if a.shape not in ((3,), (3, 3)):
        raise ValueError("inertia must be 3 principal values or a 3x3 matrix")
    m = _inertia_matrix(a)
    if not np.all(np.isfinite(m)) or np.abs(m).max() > 1e200:
        raise ValueError(f"inertia entries must be below 1e200 kg m^2 (got {np.abs(m).max():g})")
    if not np.allclose(m, m.T, rtol=0, atol=1e-9 * np.abs(m).max()):
        raise ValueError("inertia matrix must be symmetric")
    eig = np.linalg.eigvalsh(m)
    if eig.min() <= 0.0:
        raise ValueError("inertia must be positive definite (all principal moments > 0)")
    if eig.min() < lo or eig.max() > hi:
        raise ValueError(
            f"principal moments {_vec(eig)} kg m^2 are not plausible for a {what}: "
            f"allowed {lo:g} to {hi:g} kg m^2"
        )
    return value


def breaks_triangle(value) -> bool:
    """True if a principal moment exceeds the sum of the other two (no rigid body does that).

    For a rigid body I_1 = integral of (y^2 + z^2) dm and so on, hence I_1 <= I_2 + I_3 for every
    permutation (equality for a flat body). For a full tensor the principal moments are its
    eigenvalues. Tolerance: TRIANGLE_RTOL relative to the sum.
    """
    eig = np.sort(np.linalg.eigvalsh(_inertia_matrix(value)))
    return bool(eig[2] > (eig[0] + eig[1]) * (1.0 + TRIANGLE_RTOL))


def _triangle_message(value) -> str:
    eig = np.sort(np.linalg.eigvalsh(_inertia_matrix(value)))[::-1]
    return (
        f"principal moments {_vec(eig)} kg m^2 break the triangle inequality: each must be at "
        f"most the sum of the other two ({TRIANGLE_RTOL:g} relative), as for every rigid body"
    )


InertiaValue = tuple[Float, Float, Float] | tuple[Vec3, Vec3, Vec3]


class _KeyedError(ValueError):
    """A validation error that names a key below the section being validated."""

    def __init__(self, key: str, message: str):
        super().__init__(f"@{key}@ {message}")


KeyedError = _KeyedError
"""The public name, for the checks that :mod:`middeck.scenario.checks` runs (full key paths)."""
