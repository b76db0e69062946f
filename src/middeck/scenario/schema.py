"""The scenario schema: every MODEL.md parameter, with its MODEL.md default.

Keys are SI unless their name carries the unit (``altitude_km``, ``position_C_in``). Positions and
vectors name their frame. Validation is strict: unknown keys, NaN, infinities and wrong types are
errors, reported with the dotted key path by :mod:`middeck.scenario.loader`.
"""

from __future__ import annotations

import math
import unicodedata
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    field_validator,
    model_validator,
)

from ..data.thesis import DICE_THRUSTERS
from ..data.thesis import DIURNAL_TABLE_30DEG as _DIURNAL
from ..data.thesis import TABLE_D7_G as _TABLE_D7
from ..data.thesis import TABLE_D10_CM as _TABLE_CM
from ..data.thesis import TABLE_D10_G as _TABLE_G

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


# --------------------------------------------------------------------------- orbit
class Orbit(Section):
    """The host's circular orbit and the Sun geometry (MODEL.md section 3)."""

    altitude_km: Float = Field(200.0, gt=119.0, le=100000.0, description="[km] orbit altitude")
    beta_deg: Float = Field(
        23.5, ge=-90.0, le=90.0, description="[deg] Sun angle above the orbit plane"
    )
    noon_time_s: Float = Field(
        0.0, ge=-1e9, le=1e9, description="[s] time of closest approach to the Sun"
    )
    phase_of_year_rad: Float = Field(
        math.pi,
        ge=0.0,
        le=2.0 * math.pi,
        description="[rad] 0 at aphelion (4 July), pi at perihelion",
    )
    inclination_deg: Float = Field(0.0, ge=0.0, le=180.0, description="[deg] orbit inclination")
    argument_of_latitude_deg: Float = Field(
        0.0, ge=-360.0, le=360.0, description="[deg] angle from the node at t = 0"
    )
    mean_motion_rad_s: Float | None = Field(
        None, gt=0.0, le=0.01, description="[rad/s] override n (thesis: 2 pi/5400)"
    )
    earth_radius_km: Float = Field(6378.1363, gt=6000.0, le=7000.0, description="[km] R_E")


# --------------------------------------------------------------------------- host
class Surface(Section):
    """A flat host surface for drag and solar pressure (thesis Table 2.1)."""

    name: Text = Field("", max_length=200, description="surface name")
    normal_B: Vec3 = Field(description="outward normal in B")
    area_m2: Float = Field(gt=0.0, le=1e5, description="[m^2] (at most 1e5)")
    solar_k: Float = Field(ge=0.0, le=2.0, description="thesis solar factor K")
    drag_cd: Float = Field(ge=0.0, le=10.0, description="drag coefficient")
    specular: Float = Field(0.0, ge=0.0, le=1.0, description="flat-plate specular fraction")
    diffuse: Float = Field(0.0, ge=0.0, le=1.0, description="flat-plate diffuse fraction")

    @field_validator("normal_B")
    @classmethod
    def _normalise(cls, v):
        return _unit(v, "normal_B")

    @model_validator(mode="after")
    def _reflectivity(self):
        if self.specular + self.diffuse > 1.0:
            raise ValueError("specular + diffuse must not exceed 1")
        return self


THESIS_SURFACES = (
    Surface(name="nose", normal_B=(-1, 0, 0), area_m2=64.1, solar_k=1.30, drag_cd=2.0),
    Surface(name="tail", normal_B=(1, 0, 0), area_m2=64.1, solar_k=1.58, drag_cd=2.2),
    Surface(name="cargo bay", normal_B=(0, 0, 1), area_m2=367.0, solar_k=1.40, drag_cd=2.2),
    Surface(name="belly", normal_B=(0, 0, -1), area_m2=367.0, solar_k=1.02, drag_cd=2.2),
    Surface(name="starboard side", normal_B=(0, 1, 0), area_m2=212.7, solar_k=1.40, drag_cd=2.2),
    Surface(name="port side", normal_B=(0, -1, 0), area_m2=212.7, solar_k=1.40, drag_cd=2.2),
)

_NORMALS = ((-1, 0, 0), (1, 0, 0), (0, 0, 1), (0, 0, -1), (0, 1, 0), (0, -1, 0))


class Attitude(Section):
    """Host attitude mode (MODEL.md section 2)."""

    mode: Literal["lvlh", "lvlh_euler", "inertial"] = Field(
        "lvlh", description="surface pair in LVLH, Euler angles in LVLH, or inertial hold"
    )
    forward_surface: Int = Field(1, ge=1, le=6, description="surface facing the velocity (lvlh)")
    earth_surface: Int = Field(4, ge=1, le=6, description="surface facing the Earth (lvlh)")
    euler321_deg: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[deg] yaw, pitch, roll of B relative to O (within +-360)"
    )

    @field_validator("euler321_deg")
    @classmethod
    def _angles(cls, v):
        return _bounded(v, 360.0, "deg", "euler321_deg")

    @model_validator(mode="after")
    def _perpendicular(self):
        if self.mode == "lvlh":
            nf = np.array(_NORMALS[self.forward_surface - 1])
            ne = np.array(_NORMALS[self.earth_surface - 1])
            if abs(nf @ ne) > 0.5:
                allowed = [i + 1 for i in range(6) if abs(np.array(_NORMALS[i]) @ nf) < 0.5]
                raise _KeyedError(
                    "earth_surface",
                    f"surface {self.earth_surface} is not perpendicular to forward_surface "
                    f"{self.forward_surface}; allowed: {allowed}",
                )
        return self


class Host(Section):
    """The host vehicle (MODEL.md section 4). Points are structural coordinates."""

    name: Text = Field("Space Shuttle Orbiter", max_length=200, description="host name")
    mass_kg: Float = Field(68500.0, gt=0.0, description="[kg] (plausible: 100 kg to 1e7 kg)")
    inertia_kg_m2: InertiaValue = Field(
        (1206677.0, 9450050.0, 9829679.0),
        description="[kg m^2] about the CM, in B (principal moments 0.01 to 1e12, each at most "
        "the sum of the other two)",
    )
    cm_structural_in: Vec3 | None = Field((1080.0, 0.0, 380.0), description="[in] CM")
    cp_structural_in: Vec3 | None = Field((1192.0, 0.0, 270.0), description="[in] CP")
    home_structural_in: Vec3 | None = Field(
        (490.0, 0.0, 370.0), description="[in] free-flyer home point"
    )
    cm_structural_m: Vec3 | None = Field(None, description="[m] CM (instead of _in)")
    cp_structural_m: Vec3 | None = Field(None, description="[m] CP (instead of _in)")
    home_structural_m: Vec3 | None = Field(None, description="[m] home point (instead of _in)")
    rotation: Literal["free_drift", "ideal_hold"] = Field(
        "free_drift", description="integrate the host's rotation, or hold the nominal attitude"
    )
    attitude: Attitude = Attitude()
    surfaces: list[Surface] = Field(
        default_factory=lambda: list(THESIS_SURFACES),
        min_length=1,
        description="flat surfaces for drag and SRP",
    )

    @field_validator("inertia_kg_m2")
    @classmethod
    def _inertia(cls, v):
        _check_inertia(v, 1e-2, 1e12, "host")
        if breaks_triangle(v):
            raise ValueError(_triangle_message(v))
        return v

    @field_validator("mass_kg")
    @classmethod
    def _mass(cls, v):
        return _plausible(v, 100.0, 1e7, "kg", "host mass")

    @field_validator("cm_structural_in", "cp_structural_in", "home_structural_in")
    @classmethod
    def _points_in(cls, v, info):
        return v if v is None else _bounded(v, 1e5, "in", info.field_name)

    @field_validator("cm_structural_m", "cp_structural_m", "home_structural_m")
    @classmethod
    def _points_m(cls, v, info):
        return v if v is None else _bounded(v, 2500.0, "m", info.field_name)

    @model_validator(mode="before")
    @classmethod
    def _one_unit_per_point(cls, data):
        if isinstance(data, dict):
            for p in ("cm", "cp", "home"):
                if data.get(f"{p}_structural_m") is not None:
                    data = dict(data)
                    data.setdefault(f"{p}_structural_in", None)
        return data

    @model_validator(mode="after")
    def _points(self):
        for p in ("cm", "cp", "home"):
            a, b = getattr(self, f"{p}_structural_in"), getattr(self, f"{p}_structural_m")
            if (a is None) == (b is None):
                raise _KeyedError(
                    f"{p}_structural_m" if b is not None else f"{p}_structural_in",
                    f"give exactly one of {p}_structural_in and {p}_structural_m",
                )
        return self

    def point_m(self, name: str) -> np.ndarray:
        """Structural point ``name`` (cm, cp or home) in metres."""
        from ..core.constants import INCH

        v = getattr(self, f"{name}_structural_m")
        if v is not None:
            return np.asarray(v, dtype=float)
        return np.asarray(getattr(self, f"{name}_structural_in"), dtype=float) * INCH

    @property
    def inertia_matrix(self) -> np.ndarray:
        return _inertia_matrix(self.inertia_kg_m2)


# --------------------------------------------------------------------------- cabin, free-flyer
MAX_AIR_SPEED_M_S = 10.0
"""[m/s] the fastest cabin air flow accepted (ISS ventilation: 0.08-0.2 m/s)."""


class Cabin(Section):
    """Cabin air (MODEL.md section 11). Density scales with pressure at fixed temperature."""

    pressure_psi: Float = Field(14.7, gt=0.0, le=30.0, description="[psi] cabin pressure")
    reference_pressure_psi: Float = Field(14.7, gt=0.0, le=30.0, description="[psi]")
    reference_density_kg_m3: Float = Field(
        1.2, gt=0.0, le=5.0, description="[kg/m^3] at the reference pressure"
    )
    ventilation_C_m_s: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[m/s] uniform air flow in C (speed at most 10 m/s)"
    )
    box_min_C_m: Vec3 = Field(
        (-0.45, -1.6, -0.9),
        description="[m] lower corner of the region the CM must stay in (huge values: no box)",
    )
    box_max_C_m: Vec3 = Field((0.9, 1.6, 0.9), description="[m] upper corner of that region")

    @field_validator("ventilation_C_m_s")
    @classmethod
    def _air_speed(cls, v):
        speed = math.hypot(*v)
        if not speed <= MAX_AIR_SPEED_M_S:
            raise ValueError(
                f"the air speed must be at most {MAX_AIR_SPEED_M_S:g} m/s (cabin ventilation is "
                f"0.08-0.2 m/s on the ISS) (got {_vec(v)})"
            )
        return v

    def box_text(self) -> str:
        """The box as ``[lo, hi] x [lo, hi] x [lo, hi] m``."""
        lo, hi = self.box_min_C_m, self.box_max_C_m
        return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi, strict=True)) + " m"

    def outside(self, point) -> bool:
        """True unless ``point`` [m, C] is strictly inside the box."""
        p = np.asarray(point, dtype=float)
        return bool(np.any(p <= self.box_min_C_m) or np.any(p >= self.box_max_C_m))

    @property
    def density(self) -> float:
        return self.reference_density_kg_m3 * self.pressure_psi / self.reference_pressure_psi

    @model_validator(mode="after")
    def _box(self):
        lo, hi = np.array(self.box_min_C_m), np.array(self.box_max_C_m)
        if np.any(lo >= 0.0) or np.any(hi <= 0.0):
            raise ValueError("the cabin box must contain the home point (box_min < 0 < box_max)")
        return self


THESIS_DICE_INERTIA = (0.0477, 0.00923, 0.00923)
"""[kg m^2] DICE's principal inertia as the thesis gives it. It breaks the triangle inequality
(0.0477 > 2 x 0.00923), so no rigid body has it; it is kept as given to reproduce the thesis."""


class FreeFlyer(Section):
    """The free-flyer (MODEL.md section 12)."""

    name: Text = Field("DICE", max_length=200, description="free-flyer name")
    mass_kg: Float = Field(
        22.7, gt=0.0, le=1000.0, description="[kg] (50 lb; plausible: 0.001 kg to 1000 kg)"
    )
    inertia_kg_m2: InertiaValue = Field(
        THESIS_DICE_INERTIA,
        description="[kg m^2] principal, in D (principal moments 1e-8 to 1e4, each at most the "
        "sum of the other two)",
    )
    allow_nonphysical_inertia: Bool | None = Field(
        None,
        description="accept principal moments that break the triangle inequality (no rigid body "
        "has them); default: only the thesis's own DICE values, which do",
    )
    radius_m: Float = Field(0.1515, gt=0.0, le=2.0, description="[m] disc radius facing jets")
    envelope_m: Vec3 = Field((0.3, 0.3, 0.15), description="[m] bus size")
    cm_offset_D_m: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[m] CM relative to the geometric centre, in D"
    )
    drag_cd: Float = Field(1.05, ge=0.0, le=10.0, description="cabin-drag coefficient")
    drag_area_m2: Float | None = Field(
        None, gt=0.0, le=10.0, description="[m^2] cabin-drag area (default pi R^2)"
    )

    @field_validator("inertia_kg_m2")
    @classmethod
    def _inertia(cls, v):
        return _check_inertia(v, 1e-8, 1e4, "free-flyer")

    @field_validator("mass_kg")
    @classmethod
    def _mass(cls, v):
        return _plausible(v, 1e-3, 1000.0, "kg", "free-flyer mass")

    @field_validator("envelope_m")
    @classmethod
    def _positive(cls, v):
        if min(v) <= 0 or max(v) > 10.0:
            raise ValueError(f"envelope sizes must be > 0 and at most 10 m (got {_vec(v)})")
        return v

    @field_validator("cm_offset_D_m")
    @classmethod
    def _offset(cls, v):
        return _bounded(v, 10.0, "m", "cm_offset_D_m")

    @model_validator(mode="after")
    def _rigid_body(self):
        allowed = self.allow_nonphysical_inertia
        if allowed is None:  # the thesis's values are kept as given (docs/model.md)
            allowed = tuple(self.inertia_kg_m2) == THESIS_DICE_INERTIA
        if not allowed and breaks_triangle(self.inertia_kg_m2):
            raise _KeyedError(
                "inertia_kg_m2",
                _triangle_message(self.inertia_kg_m2)
                + " (set freeflyer.allow_nonphysical_inertia = true to keep them)",
            )
        return self

    @property
    def inertia_matrix(self) -> np.ndarray:
        return _inertia_matrix(self.inertia_kg_m2)

    @property
    def cabin_drag_area(self) -> float:
        return self.drag_area_m2 if self.drag_area_m2 is not None else math.pi * self.radius_m**2


# --------------------------------------------------------------------------- disturbances
class Toggle(Section):
    enabled: Bool = Field(True, description="include this source")


class DragSettings(Toggle):
    corotating_atmosphere: Bool = Field(False, description="subtract the Earth-fixed atmosphere")


class SrpSettings(Toggle):
    model: Literal["heald1997", "flat_plate"] = Field(
        "heald1997", description="thesis K S model, or flat plates with specular/diffuse parts"
    )


class AtmosphereSettings(Section):
    """Density model (MODEL.md section 5)."""

    model: Literal["heald1997", "nrlmsis"] = Field(
        "heald1997", description="thesis density model, or NRLMSIS 2.1 through pymsis"
    )
    diurnal: Literal["smooth", "stepped"] = Field(
        "smooth", description="diurnal table: periodic spline, or held per hour (thesis)"
    )
    diurnal_applies_to: Literal["temperature", "density"] = Field(
        "temperature", description="diurnal factor on T (thesis code) or on rho (eq. 2.19)"
    )
    diurnal_factors: list[Annotated[Float, Field(gt=0.5, lt=2.0)]] = Field(
        default_factory=lambda: list(_DIURNAL),
        min_length=24,
        max_length=24,
        description="Table 2.2 factors at local solar hours 0-23",
    )
    reference_density_kg_m3: Float = Field(
        2.5e-8, gt=0.0, le=1e-4, description="[kg/m^3] density at 119 km"
    )
    epoch: Str = Field(
        "2000-03-20T12:00:00",
        description="UTC date-time at t = 0 (NRLMSIS), ISO 8601, years 1957-2200",
    )
    f107_sfu: Float = Field(150.0, ge=50.0, le=400.0, description="[sfu] daily F10.7")
    f107a_sfu: Float = Field(150.0, ge=50.0, le=400.0, description="[sfu] 81-day mean F10.7")
    ap: Float = Field(15.0, ge=0.0, le=400.0, description="daily Ap index")
    nrlmsis_sample_s: Float = Field(
        10.0,
        ge=0.0,
        le=600.0,
        description="[s] NRLMSIS grid, interpolated in log density between points (0: "
        "evaluate at every half-step)",
    )

    @field_validator("epoch")
    @classmethod
    def _iso(cls, v):
        import datetime as dt

        shown = v if len(v) <= 40 else v[:37] + "..."
        try:
            when = dt.datetime.fromisoformat(v)
        except ValueError:
            raise ValueError(
                f"must be an ISO 8601 date-time such as 2000-03-20T12:00:00 (got {shown!r})"
            ) from None
        if when.tzinfo is not None:  # numpy takes naive UTC; an offset is converted
            when = when.astimezone(dt.UTC).replace(tzinfo=None)
            v = when.isoformat()
        if not 1957 <= when.year <= 2200:
            raise ValueError(f"the year must be 1957-2200 (got {shown!r})")
        if np.isnat(np.datetime64(v, "s")):
            raise ValueError(f"must be an ISO 8601 date-time (got {shown!r})")
        return v


class Jet(Section):
    """A round cabin jet: a locker fan, a vent or any user-defined source."""

    name: Text = Field(max_length=64, description="jet name")
    position_C_in: Vec3 | None = Field(None, description="[in] nozzle centre relative to home")
    position_C_m: Vec3 | None = Field(None, description="[m] nozzle centre relative to home")
    direction_C: Vec3 = Field(description="jet direction in C")
    diameter_m: Float = Field(0.05, gt=0.0, le=2.0, description="[m] nozzle diameter D")
    exit_speed_m_s: Float = Field(2.0, ge=0.0, le=50.0, description="[m/s] exit speed v_d")

    @field_validator("direction_C")
    @classmethod
    def _normalise(cls, v):
        return _unit(v, "direction_C")

    @field_validator("position_C_in")
    @classmethod
    def _where_in(cls, v):
        return v if v is None else _bounded(v, 4000.0, "in", "position_C_in")

    @field_validator("position_C_m")
    @classmethod
    def _where_m(cls, v):
        return v if v is None else _bounded(v, 100.0, "m", "position_C_m")

    @model_validator(mode="after")
    def _one_position(self):
        if (self.position_C_in is None) == (self.position_C_m is None):
            raise ValueError("give exactly one of position_C_in and position_C_m")
        return self

    @property
    def position_m(self) -> np.ndarray:
        from ..core.constants import INCH

        if self.position_C_m is not None:
            return np.asarray(self.position_C_m, dtype=float)
        return np.asarray(self.position_C_in, dtype=float) * INCH


def _locker_fans() -> list[Jet]:
    fwd = {
        "F1": (0, 12),
        "F2": (9, 6),
        "F3": (9, 0),
        "F4": (9, -6),
        "F5": (0, 6),
        "F6": (0, -6),
        "F7": (-9, 6),
        "F8": (-9, 0),
        "F9": (-9, -6),
    }
    aft = {
        "A1": (-18, 6),
        "A2": (-18, 0),
        "A3": (-18, -6),
        "A4": (-9, 6),
        "A5": (-9, 0),
        "A6": (-9, -6),
    }
    fans = [
        Jet(name=k, position_C_in=(-24.0, y, z), direction_C=(1, 0, 0)) for k, (y, z) in fwd.items()
    ]
    fans += [
        Jet(name=k, position_C_in=(42.0, y, z), direction_C=(-1, 0, 0)) for k, (y, z) in aft.items()
    ]
    return fans


THESIS_FANS = tuple(_locker_fans())


class AirJetSettings(Toggle):
    """Cabin air jets (MODEL.md section 11)."""

    model: Literal["momentum", "heald1997"] = Field(
        "momentum", description="momentum-conserving jet (default) or the thesis model"
    )
    turbulence_factor: Float = Field(
        10.0, ge=1.0, le=50.0, description="a: 3.3 turbulent, 10 laminar (thesis)"
    )
    weight: Literal["stepped", "smooth"] = Field("stepped", description="heald1997 weight table")
    accuracy: Literal["fast", "exact"] = Field(
        "fast",
        description="momentum model's intercept: a precomputed table to 1e-9 of each jet's flux "
        "(fast), or ring quadrature to 1e-12 (exact)",
    )
    fans: list[Jet] = Field(
        default_factory=lambda: list(THESIS_FANS),
        description="switchable fans (thesis: the 15 locker fans)",
    )
    fans_on: list[Str] = Field(
        default_factory=lambda: [f.name for f in THESIS_FANS],
        description="names of the fans that run",
    )
    extra_jets: list[Jet] = Field(default_factory=list, description="always on when listed")

    @model_validator(mode="after")
    def _names(self):
        names = [f.name for f in self.fans] + [j.name for j in self.extra_jets]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"duplicate jet names {sorted(dup)}")
        fan_names = [f.name for f in self.fans]
        for i, n in enumerate(self.fans_on):
            if n not in fan_names:
                raise _KeyedError(f"fans_on[{i}]", f"unknown fan {n!r}; allowed: {fan_names}")
        return self


# --------------------------------------------------------------------------- air field (issue 15)
class AirFieldFrame(Section):
    """Where the field's own frame G sits in the cabin frame C."""

    origin_C_m: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[m] origin of the field's frame G relative to home, in C"
    )
    euler321_deg: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[deg] yaw, pitch, roll of G relative to C (3-2-1)"
    )


class AirFieldSettings(Toggle):
    """Cabin air from a CFD or measured velocity field (docs/airflow.md)."""

    enabled: Bool = Field(False, description="fly the free-flyer through a velocity field")
    file: Str | None = Field(
        None,
        description="NetCDF (.nc) or Zarr (.zarr) field: x, y, z [m], optional time [s], u, v, "
        "w [m/s] (make one with `middeck airflow import`)",
    )
    frame: AirFieldFrame = AirFieldFrame()
    scale: Float = Field(1.0, ge=0.0, le=100.0, description="multiplies every field velocity")
    time_offset_s: Float = Field(
        0.0, ge=-1e8, le=1e8, description="[s] field time at t = 0 of the run"
    )
    time_mode: Literal["hold", "loop"] = Field(
        "hold", description="past the field's last time: hold its last values, or start again"
    )
    outside: Literal["zero", "nearest", "stop"] = Field(
        "zero",
        description="outside the field's extent: no field wind, the nearest value, or stop the run",
    )
    shell_points: Int = Field(
        6,
        ge=1,
        le=200,
        description="points of the free-flyer's shell that feel the local wind: 1 (the centre, "
        "no shear torque), 6 (octahedron), 12 (icosahedron) or any even number from 6",
    )
    shell_radius_m: Float | None = Field(
        None, gt=0.0, le=2.0, description="[m] radius of the shell points (default sqrt(3)/2 R_ff)"
    )
    combine: Literal["replace", "add"] = Field(
        "replace",
        description="the field is all the cabin air (air_jets and cabin_drag off), or it adds to "
        "the uniform ventilation and the jets (cabin_drag off: the field's drag includes it)",
    )
    max_memory_mb: Float = Field(
        2048.0, gt=0.0, le=1e6, description="[MB] the most of the field one run may load"
    )

    @model_validator(mode="after")
    def _needs_file(self):
        if self.enabled and not self.file:
            raise _KeyedError("file", "an enabled air field needs a file (a NetCDF or Zarr field)")
        if self.shell_points != 1 and (self.shell_points % 2 or self.shell_points < 6):
            raise _KeyedError(
                "shell_points", f"must be 1 or an even number >= 6 (got {self.shell_points})"
            )
        return self


class Disturbances(Section):
    """One table per disturbance source (:mod:`middeck.core.sources`), each with ``enabled``.

    Switching a host torque (``drag``, ``srp``, ``gravity_gradient``) off removes it from the
    host's rotation as well as from the free-flyer; ``host_rotation`` then carries the
    kinematics of whatever rotation remains.
    """

    drag: DragSettings = DragSettings()
    srp: SrpSettings = SrpSettings()
    gravity_gradient: Toggle = Field(
        Toggle(), description="the host's gravity-gradient torque and what it turns"
    )
    host_rotation: Toggle = Field(
        Toggle(), description="kinematics of the host's rotation away from its nominal rate"
    )
    orbital_offset: Toggle = Field(
        Toggle(), description="tidal gravity and the nominal orbital rotation (Clohessy-Wiltshire)"
    )
    flyer_gravity_gradient: Toggle = Field(
        Toggle(), description="the gravity-gradient torque on the free-flyer itself"
    )
    flyer_gyroscopic: Toggle = Field(
        Toggle(), description="the free-flyer's own gyroscopic term as it turns in the cabin"
    )
    air_jets: AirJetSettings = AirJetSettings()
    cabin_drag: Toggle = Toggle()
    atmosphere: AtmosphereSettings = AtmosphereSettings()
    air_field: AirFieldSettings = AirFieldSettings()


# --------------------------------------------------------------------------- runs
MAX_STEPS = 10**8
"""Most integration steps of a closed-loop run (duration_s / dt_s)."""
MAX_RECORDED = 10**6
"""Most recorded samples of a run (steps / record_every): about 1-2 GB of records."""
MAX_SURVEY_STEPS = 10**6
"""Most steps of a survey, which records every step (about 0.6 GB)."""


def _check_steps(duration: float, dt: float, max_steps: int = MAX_STEPS) -> int:
    ratio = duration / dt
    if not ratio <= max_steps:  # also catches an overflow to inf
        raise _KeyedError(
            "dt_s",
            f"{duration:g} s at dt_s = {dt:g} s would be {ratio:.3g} steps; at most "
            f"{max_steps:.0e} (raise dt_s or shorten duration_s)",
        )
    steps = round(ratio)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(duration, 1.0):
        raise _KeyedError(
            "duration_s", f"must be a positive whole multiple of dt_s = {dt} (got {duration})"
        )
    return steps


class SurveySettings(Section):
    """The open-loop disturbance survey (thesis chapter 3: 7-minute runs at 1 s steps)."""

    duration_s: Float = Field(420.0, gt=0.0, le=1e7, description="[s]")
    dt_s: Float = Field(1.0, gt=0.0, le=100.0, description="[s] fixed step")
    trajectory: Literal["drift", "home"] = Field(
        "drift", description="drift freely from home (thesis), or stay at home at rest"
    )

    @model_validator(mode="after")
    def _multiple(self):
        _check_steps(self.duration_s, self.dt_s, MAX_SURVEY_STEPS)
        return self


class _KeyedError(ValueError):
    """A validation error that names a key below the section being validated."""

    def __init__(self, key: str, message: str):
        super().__init__(f"@{key}@ {message}")


KeyedError = _KeyedError
"""The public name, for the checks that :mod:`middeck.scenario.checks` runs (full key paths)."""


# --------------------------------------------------------------------------- thrusters
class Thruster(Section):
    """One T-nozzle thruster of the free-flyer."""

    name: Text = Field(max_length=64, description="thruster name")
    position_D_cm: Vec3 = Field(
        description="[cm] position relative to the geometric centre, in D (within +-1000 cm)"
    )
    direction_D: Vec3 = Field(description="axis in D; positive thrust when nozzle A dominates")
    kind: Literal["t_nozzle", "single"] = Field(
        "t_nozzle",
        description="T-nozzle pushing both ways (DICE), or a single nozzle that only pushes "
        "along direction_D (Astrobee)",
    )
    force_scale: Float = Field(
        1.0, gt=0.0, le=1000.0, description="nozzle size: multiplies the force curve"
    )
    calibration_cm: Float = Field(
        0.0, ge=-2.5, le=2.5, description="[cm] valve zero error the servo does not know"
    )

    @field_validator("direction_D")
    @classmethod
    def _normalise(cls, v):
        return _unit(v, "direction_D")

    @field_validator("position_D_cm")
    @classmethod
    def _where(cls, v):
        return _bounded(v, 1000.0, "cm", "position_D_cm")


def _thesis_thrusters() -> list[Thruster]:
    return [Thruster(name=n, position_D_cm=p, direction_D=d) for n, p, d in DICE_THRUSTERS]


MIN_VALVE_STEP_CM = 1e-3
"""[cm] the smallest step between two valve positions of a force table (10 um)."""


class ForceCurveSettings(Section):
    """Nozzle A's measured force against valve position (Table D.10, bus full)."""

    csv: Str | None = Field(None, description="CSV table, read at load time relative to the file")
    source: Text = Field(
        "Heald 1997, Table D.10 (bus full)", max_length=500, description="where the table is from"
    )
    valve_position_cm: list[Annotated[Float, Field(ge=0.0, le=100.0)]] = Field(
        default_factory=lambda: list(_TABLE_CM),
        min_length=2,
        max_length=1000,
        description="[cm] valve positions, from 0 to full travel (at most 100 cm, steps of at "
        "least 0.001 cm)",
    )
    reading_g: list[Annotated[Float, Field(ge=0.0, le=1e5)]] = Field(
        default_factory=lambda: list(_TABLE_G),
        max_length=1000,
        description="[g] force-balance readings of nozzle A (0 to 1e5 g)",
    )
    g_m_s2: Float = Field(9.8, gt=0, le=20, description="[m/s^2] g for the readings (thesis 9.8)")
    reflection_factor: Float = Field(
        0.5, gt=0, le=1.0, description="force per reading (thesis: 1/2, full reflection)"
    )
    force_a_N: list[Annotated[Float, Field(ge=0.0, le=1000.0)]] | None = Field(
        None, max_length=1000, description="[N] nozzle A forces, instead of reading_g (0-1000 N)"
    )

    @field_validator("valve_position_cm")
    @classmethod
    def _steps(cls, v):
        for i in range(1, len(v)):
            if not v[i] - v[i - 1] >= MIN_VALVE_STEP_CM:
                raise ValueError(
                    f"positions must increase by at least {MIN_VALVE_STEP_CM:g} cm from one entry "
                    f"to the next (entries {i - 1} and {i}: {v[i - 1]:g}, {v[i]:g})"
                )
        return v

    @model_validator(mode="after")
    def _curve(self):
        n = len(self.force_a_N) if self.force_a_N is not None else len(self.reading_g)
        if len(self.valve_position_cm) != n:
            raise _KeyedError("reading_g", "must have one reading per valve position")
        return self  # the curve itself is checked by its builder (middeck.params.checks)

    @property
    def travel_m(self) -> float:
        """[m] full valve travel (the last table position)."""
        return float(np.asarray(self.valve_position_cm)[-1] * 0.01)


class MotorSettings(Section):
    """The valve motor and gear (MODEL.md section 13)."""

    k_m_rad_s_per_v: Float = Field(1.05, gt=0, le=100, description="[rad/s/V] 12 V = 120 rpm")
    voltage_limit_v: Float = Field(12.0, gt=0, le=100, description="[V] saturation")
    deadband_v: Float = Field(0.5, ge=0, le=10, description="[V] Coulomb-friction dead band")
    gear_cm_per_rad: Float = Field(0.5, gt=0, le=10, description="[cm/rad] valve travel per rad")


class NoiseSettings(Section):
    """Thrust noise (MODEL.md section 13)."""

    enabled: Bool = Field(True, description="include thrust noise")
    fraction: Float = Field(0.10, ge=0, le=1, description="std of each nozzle's force, as a share")
    frequency_hz: Float = Field(
        0.06, gt=0, le=100, description="[Hz] mean frequency; correlation time 1/(2 pi f)"
    )
    jitter_n: Float = Field(2e-4, ge=0, le=1, description="[N] white jitter std per nozzle")


# --------------------------------------------------------------------------- air system (issue 14)
class FanMotorSettings(Section):
    """A fan motor's speed-torque line, from its data sheet (``middeck.core.air_system``)."""

    stall_torque_N_m: Float = Field(gt=0, le=100, description="[N m] torque at zero speed")
    no_load_speed_rpm: Float = Field(gt=0, le=1e6, description="[rpm] speed at zero torque")
    governed: Bool = Field(
        False,
        description="a speed controller holds fan.speed_rpm while the motor has the torque "
        "(Astrobee); false: the speed follows the load and the air density",
    )
    efficiency: Float = Field(0.7, gt=0, le=1, description="shaft / electrical power [estimate]")


class FanSettings(Section):
    """The fans of each module: a curve at reference conditions, the fan laws, the count."""

    count: Int = Field(1, ge=1, le=16, description="identical fans per module")
    arrangement: Literal["parallel", "series"] = Field(
        "parallel", description="parallel fans add flows (thesis figure 4.7), series add pressures"
    )
    curve: Literal["polynomial", "table"] = Field(
        "polynomial", description="pressure rise as a polynomial in flow, or a measured table"
    )
    coefficients: list[Float] = Field(
        default_factory=lambda: [1.0, 0.0, -1.0],
        min_length=1,
        max_length=12,
        description="dp / pressure_scale_Pa in powers of Q / flow_scale_m3_s, ascending "
        "(default 1 - x^2: a small backward-bladed centrifugal fan [estimate])",
    )
    pressure_scale_Pa: Float | None = Field(
        None, gt=0, le=1e5, description="[Pa] polynomial pressure scale (shut-off for 1 - x^2)"
    )
    flow_scale_m3_s: Float | None = Field(
        None, gt=0, le=100, description="[m^3/s] polynomial flow scale (free delivery for 1 - x^2)"
    )
    x_max: Float = Field(
        1.0, gt=0, le=100, description="end of the polynomial's data, in Q / flow_scale_m3_s"
    )
    flow_m3_s: list[Float] | None = Field(None, description="[m^3/s] table flows, from 0")
    pressure_Pa: list[Float] | None = Field(None, description="[Pa] table pressure rises")
    reference_speed_rpm: Float = Field(3000.0, gt=0, le=1e6, description="[rpm] speed of the curve")
    speed_rpm: Float | None = Field(
        None, gt=0, le=1e6, description="[rpm] set speed (default: reference_speed_rpm)"
    )
    reference_density_kg_m3: Float = Field(
        1.2, gt=0, le=5, description="[kg/m^3] density of the curve and of the quadratic losses"
    )
    diameter_scale: Float = Field(
        1.0, gt=0, le=100, description="impeller diameter over the curve's (fan laws)"
    )
    efficiency: Float = Field(0.45, gt=0, le=1, description="air / shaft power [estimate]")
    motor: FanMotorSettings | None = Field(None, description="speed-torque line (optional)")
    source: Str = Field("", description="where the fan data are from")


class ValveLawSettings(Section):
    """Open share of nozzle A against valve position; nozzle B mirrors it on a T-nozzle."""

    kind: Literal["wedge", "flap", "table"] = Field(
        "wedge", description="DICE's wedge, Astrobee's flap, or a measured table"
    )
    travel_cm: Float = Field(5.0, gt=0, le=100, description="[cm] wedge travel (thesis BMU 5.0)")
    closed_cm: Float | None = Field(
        None, gt=0, le=100, description="[cm] wedge: where nozzle A shuts (default: the travel)"
    )
    exponent: Float = Field(2.0, gt=0, le=10, description="wedge: gap area ~ travel^exponent")
    gap_ratio: Float = Field(
        1.0, gt=0, le=1e3, description="wedge: gap area over exit area, fully open"
    )
    intake_height_m: Float = Field(0.5154 * 0.0254, gt=0, le=1, description="[m] flap: h")
    flap_length_m: Float = Field(0.5353 * 0.0254, gt=0, le=1, description="[m] flap: L")
    min_angle_deg: Float = Field(15.68, ge=0, lt=90, description="[deg] flap: closed angle")
    max_angle_deg: Float = Field(79.91, gt=0, le=90, description="[deg] flap: fully open angle")
    radians_per_cm: Float = Field(
        1.0, gt=0, le=100, description="flap: [rad] of flap per [cm] of valve position"
    )
    valve_position_cm: list[Float] | None = Field(None, description="[cm] table positions, from 0")
    open_fraction: list[Float] | None = Field(None, description="table: open share of nozzle A")

    @property
    def travel_m(self) -> float:
        """[m] full valve travel."""
        if self.kind == "flap":
            return (
                math.radians(self.max_angle_deg - self.min_angle_deg) / self.radians_per_cm * 0.01
            )
        if self.kind == "table":
            return self.valve_position_cm[-1] * 0.01
        return self.travel_cm * 0.01

    @model_validator(mode="after")
    def _law(self):
        if self.kind == "flap" and self.max_angle_deg <= self.min_angle_deg:
            raise _KeyedError("max_angle_deg", "must exceed min_angle_deg")
        if self.kind == "wedge" and self.closed_cm is not None and self.closed_cm > self.travel_cm:
            raise _KeyedError("closed_cm", f"must be <= travel_cm = {self.travel_cm}")
        if self.kind == "table":
            x, a = self.valve_position_cm, self.open_fraction
            if x is None or a is None or len(x) != len(a) or len(x) < 2:
                raise _KeyedError(
                    "open_fraction",
                    "a table law needs matching valve_position_cm and open_fraction",
                )
            if abs(x[0]) > 0 or any(
                not b - c >= MIN_VALVE_STEP_CM for b, c in zip(x[1:], x[:-1], strict=True)
            ):
                raise _KeyedError(
                    "valve_position_cm",
                    f"must start at 0 and increase by at least {MIN_VALVE_STEP_CM:g} cm per entry",
                )
            if x[-1] > 100.0:
                raise _KeyedError("valve_position_cm", "a valve travels at most 100 cm")
            if any(not 0.0 <= v <= 1.0 for v in a) or any(
                b > c for b, c in zip(a[1:], a[:-1], strict=True)
            ):
                raise _KeyedError("open_fraction", "must lie in [0, 1] and not rise with position")
        return self


class AirClusterSettings(Section):
    """A pressure node behind a duct from the main plenum (thesis recommendation 4)."""

    name: Str = Field(description="cluster name")
    units: list[Str] = Field(min_length=1, description="thrusters whose nozzles it feeds")
    duct_k_Pa_s2_m6: Float = Field(
        0.0, ge=0, le=1e12, description="[Pa s^2/m^6] duct loss dp = k Q^2 at the fan's density"
    )


class AirModuleSettings(Section):
    """One fan set, its plenum and the nozzles it feeds (Astrobee has two, DICE one)."""

    name: Str = Field("plenum", description="module name")
    units: list[Str] | None = Field(None, description="thrusters it feeds (default: all)")
    open_area_m2: list[Annotated[Float, Field(gt=0, le=1)]] = Field(
        min_length=1, description="[m^2] fully open area of each nozzle: one value, or one per unit"
    )
    nozzle_cd: list[Annotated[Float, Field(gt=0, le=1.2)]] = Field(
        default_factory=lambda: [0.8],
        min_length=1,
        description="discharge coefficient: one value, or one per unit (A and B alike)",
    )
    leak_area_m2: Float = Field(0.0, ge=0, le=1, description="[m^2] effective leak area (Cd A)")
    internal_k_Pa_s2_m6: Float = Field(
        0.0, ge=0, le=1e12, description="[Pa s^2/m^6] inlet and electronics, k Q^2 at fan density"
    )
    internal_linear_Pa_s_m3: Float = Field(
        0.0, ge=0, le=1e9, description="[Pa s/m^3] laminar (viscous) loss k_1 Q, density-free"
    )
    clusters: list[AirClusterSettings] = Field(
        default_factory=list, description="pressure nodes with ducts (default: one plenum)"
    )
    plenum_volume_m3: Float | None = Field(
        None, gt=0, le=10, description="[m^3] for the filling time constant (an output)"
    )


class AirSystemSettings(Section):
    """The fan-plenum-nozzle model (``thrusters.model = "plenum"``; docs/air_system.md)."""

    source: Str = Field("", description="where the values are from")
    fan: FanSettings = Field(description="the fans of every module")
    valve: ValveLawSettings = ValveLawSettings()
    modules: list[AirModuleSettings] = Field(min_length=1, max_length=16, description="modules")
    jet_contraction: Float = Field(1.0, gt=0, le=2, description="Cd_c of T = rho Q^2/(Cd_c A)")
    thrust_factor: Float = Field(1.0, gt=0, le=10, description="empirical factor (Astrobee 1.25)")
    failed_valve: Literal["neutral", "open", "closed"] = Field(
        "neutral",
        description="where a failed thruster's valve is stuck: its neutral (a T-nozzle's middle, "
        "a single nozzle shut), 'open' (valve position 0: nozzle A fully open) or 'closed' (the "
        "full travel: nozzle A shut, a T-nozzle's B fully open); its nozzles still draw on the "
        "fans",
    )
    internal_k_factor: Float = Field(
        1.0,
        gt=0,
        le=100,
        description="multiplies every module's internal_k_Pa_s2_m6 (a plain number for an "
        "[envelope] range over the calibration's uncertainty)",
    )
    leak_area_factor: Float = Field(
        1.0, ge=0, le=100, description="multiplies every module's leak_area_m2 (as above)"
    )
    nozzle_cd_factor: Float = Field(
        1.0, gt=0, le=2, description="multiplies every nozzle's discharge coefficient (as above)"
    )

    def check(self, units: list) -> None:
        """Cross-check against the thrusters: every unit fed once, lists of the right length."""
        names = [u.name for u in units]
        fed: dict[str, int] = {}
        for i, m in enumerate(self.modules):
            key = f"air_system.modules[{i}]"
            mine = names if m.units is None else m.units
            for n in mine:
                if n not in names:
                    raise _KeyedError(f"{key}.units", f"unknown thruster {n!r}; allowed: {names}")
                if n in fed:
                    raise _KeyedError(f"{key}.units", f"{n!r} is fed by two modules")
                fed[n] = i
            for what in ("open_area_m2", "nozzle_cd"):
                n = len(getattr(m, what))
                if n not in (1, len(mine)):
                    raise _KeyedError(
                        f"{key}.{what}", f"has {n} values: give one, or one per unit ({len(mine)})"
                    )
            seen: set[str] = set()
            for j, c in enumerate(m.clusters):
                for n in c.units:
                    if n not in mine or n in seen:
                        raise _KeyedError(
                            f"{key}.clusters[{j}].units",
                            f"{n!r} is not a unit of this module, or is in two clusters",
                        )
                    seen.add(n)
            if m.clusters and len(seen) != len(mine):
                raise _KeyedError(f"{key}.clusters", "every unit of the module needs a cluster")
        missing = [n for n in names if n not in fed]
        if missing:
            raise _KeyedError("air_system.modules", f"no module feeds {missing}")


class Thrusters(Section):
    """The free-flyer's air thrusters (MODEL.md sections 13-14)."""

    enabled: Bool = Field(True, description="thrusters installed")
    units: list[Thruster] = Field(
        default_factory=_thesis_thrusters,
        min_length=1,
        max_length=64,
        description="thruster positions and axes (thesis: 3 clusters)",
    )
    failed: list[Str] = Field(default_factory=list, description="names of dead thrusters")
    force_curve: ForceCurveSettings = ForceCurveSettings()
    motor: MotorSettings = MotorSettings()
    noise: NoiseSettings = NoiseSettings()
    lag_time_constant_s: Float = Field(0.05, ge=0, le=10, description="[s] first-order thrust lag")
    plenum_imbalance: Bool = Field(False, description="per-nozzle gains from Table D.7")
    plenum_readings_g: list[Float] = Field(
        default_factory=lambda: list(_TABLE_D7),
        description="[g] per-nozzle readings A1, B1, A2, B2, ... for the imbalance option",
    )
    model: Literal["table", "plenum"] = Field(
        "table",
        description="thrust from the measured force table at a steady plenum pressure, or "
        "from the fan-plenum-nozzle model of air_system",
    )
    air_system: AirSystemSettings | None = Field(None, description="fans, plenum and nozzles")

    @model_validator(mode="after")
    def _air_system(self):
        a = self.air_system
        if a is not None:
            a.check(self.units)
            travel = self.force_curve.travel_m
            if abs(a.valve.travel_m - travel) > 1e-4 * travel:
                raise _KeyedError(
                    "air_system.valve",
                    f"valve travel {a.valve.travel_m * 100:.6g} cm differs from the force "
                    f"curve's {travel * 100:.6g} cm",
                )
        if self.model == "plenum" and a is None:
            raise _KeyedError("air_system", "required when thrusters.model = 'plenum'")
        return self

    @model_validator(mode="after")
    def _check(self):
        names = [u.name for u in self.units]
        if len(set(names)) != len(names):
            raise _KeyedError("units", "thruster names must be unique")
        for i, n in enumerate(self.failed):
            if n not in names:
                raise _KeyedError(f"failed[{i}]", f"unknown thruster {n!r}; allowed: {names}")
        if self.plenum_imbalance and len(self.plenum_readings_g) != 2 * len(self.units):
            raise _KeyedError(
                "plenum_readings_g", f"needs {2 * len(self.units)} readings, two per thruster"
            )
        if any(r <= 0 for r in self.plenum_readings_g):
            raise _KeyedError("plenum_readings_g", "readings must be > 0")
        return self  # the geometry is checked by its builder (middeck.params.checks)


class Allocation(Section):
    """How the wrench is shared among the thrusters (MODEL.md section 14)."""

    method: Literal["scale", "redistribute", "bounded_lsq"] = Field(
        "scale",
        description="pseudo-inverse scaled into the limits; redistribution of saturated "
        "thrusters through the null space (redundant sets); or weighted bounded least squares",
    )
    torque_priority: Float = Field(
        10.0,
        gt=0.0,
        le=1e6,
        description="weight of torque residuals over force residuals (per lever arm) when a "
        "wrench is out of reach (redistribute, bounded_lsq)",
    )


# --------------------------------------------------------------------------- control, sensor
class ChannelGains(Section):
    """PID gains of three channels (x, y, z)."""

    kp: Vec3 = Field(description="proportional gains [N/m or N m/rad]")
    ki: Vec3 = Field(description="integral gains [N/(m s) or N m/(rad s)]")
    kd: Vec3 = Field(description="derivative gains [N s/m or N m s/rad]")

    @model_validator(mode="after")
    def _nonneg(self):
        for name in ("kp", "ki", "kd"):
            if min(getattr(self, name)) < 0:
                raise _KeyedError(name, "gains must be >= 0")
            if max(getattr(self, name)) > 1e6:
                raise _KeyedError(
                    name, f"gains must be at most 1e6 (got {_vec(getattr(self, name))})"
                )
        return self


class Tuning(Section):
    """How the PID gains are chosen."""

    method: Literal[
        "pole_placement", "manual", "zn_classic", "zn_some_overshoot", "zn_no_overshoot"
    ] = Field(
        "pole_placement",
        description="pole placement on the double integrator, given gains, or "
        "Ziegler-Nichols on the channel plant",
    )
    position_bandwidth_rad_s: Float = Field(
        0.4, gt=0, le=20, description="[rad/s] position closed-loop pole"
    )
    attitude_bandwidth_rad_s: Float = Field(
        1.0, gt=0, le=50, description="[rad/s] attitude closed-loop pole"
    )
    damping: Float = Field(0.8, gt=0, le=5, description="closed-loop damping ratio")


class ThesisDrive(Section):
    """The thesis's drive: PID output through T(s) = K s / (s^2 + a1 s + a0) as voltage."""

    gain: Float = Field(1000.0, gt=0, le=1e6, description="K of T(s) (thesis 1000)")
    a1: Float = Field(4.0, gt=0, le=1e4, description="[1/s] T(s) denominator (illegible: assumed)")
    a0: Float = Field(4.0, gt=0, le=1e6, description="[1/s^2] T(s) denominator (assumed)")
    bandwidth_rad_s: Float = Field(
        0.035,
        gt=0,
        le=10,
        description="[rad/s] PID pole placement on "
        "the loop's low-frequency plant (thesis gains illegible)",
    )
    attitude_bandwidth_rad_s: Float = Field(
        0.5, gt=0, le=50, description="[rad/s] the same for the attitude channels"
    )
    damping: Float = Field(0.48, gt=0, le=5, description="damping of that design")


class Waypoint(Section):
    time_s: Float = Field(ge=0, le=1e8, description="[s] when this waypoint becomes the target")
    position_C_m: Vec3 = Field(
        description="[m] target position of the CM in C, inside the cabin box"
    )


class Control(Section):
    """The stationkeeping controller (MODEL.md section 15)."""

    enabled: Bool = Field(True, description="closed loop; false gives the open-loop drift")
    rate_hz: Float = Field(10.0, gt=0, le=1000, description="[Hz] controller rate")
    drive: Literal["valve_servo", "thesis_voltage"] = Field(
        "valve_servo",
        description="valve-position servo through the inverse force curve, or the "
        "thesis's voltage through T(s)",
    )
    tuning: Tuning = Tuning()
    position: ChannelGains | None = Field(None, description="manual position gains")
    attitude: ChannelGains | None = Field(None, description="manual attitude gains")
    derivative_filter_s: Float = Field(0.2, ge=0, le=100, description="[s] derivative filter")
    anti_windup_s: Float = Field(
        5.0, ge=0, le=1e4, description="[s] back-calculation time constant (0: none)"
    )
    servo_gain_v_per_m: Float = Field(1500.0, gt=0, le=1e6, description="[V/m] valve servo gain")
    reference: Literal["profile", "step"] = Field(
        "profile", description="time-optimal rest-to-rest profile, or jump to each target"
    )
    accel_fraction: Float = Field(
        0.7, gt=0, le=1.0, description="share of the free authority the profile may use"
    )
    max_speed_m_s: Float = Field(0.1, gt=0, le=1.0, description="[m/s] profile cruise speed")
    settle_band_m: Float = Field(0.02, gt=0, le=1.0, description="[m] settling band")
    waypoints: list[Waypoint] = Field(default_factory=list, description="targets in time order")
    thesis: ThesisDrive = ThesisDrive()

    @model_validator(mode="after")
    def _gains(self):
        if self.tuning.method == "manual" and (self.position is None or self.attitude is None):
            raise _KeyedError("position", "manual tuning needs position and attitude gains")
        times = [w.time_s for w in self.waypoints]
        if times != sorted(times):
            raise _KeyedError("waypoints", "waypoints must be in time order")
        return self


class Sensor(Section):
    """Position and attitude sensing (the thesis assumes a perfect vision system)."""

    rate_hz: Float | None = Field(
        None, gt=0, le=10000, description="[Hz] sample rate (default: every step)"
    )
    position_noise_m: Float = Field(0.0, ge=0, le=1, description="[m] white noise per axis")
    attitude_noise_rad: Float = Field(0.0, ge=0, le=1, description="[rad] white noise per axis")
    latency_s: Float = Field(0.0, ge=0, le=100, description="[s] measurement delay")


class Requirements(Section):
    """Stationkeeping requirements (MODEL.md section 16; thesis section 4.1)."""

    runaway_distance_m: Float = Field(3.5, gt=0, le=100, description="[m] free run to a wall")
    impact_energy_limit_J: Float = Field(0.5, gt=0, le=100, description="[J] runaway impact")
    max_speed_m_s: Float | None = Field(
        None,
        gt=0,
        le=10,
        description="[m/s] speed limit under control (default: the impact-energy speed)",
    )
    hold_rms_error_m: Float = Field(0.005, gt=0, le=1, description="[m] RMS hold error")
    min_cooling_flow_m3_s: Float | None = Field(
        None,
        gt=0,
        le=100,
        description="[m^3/s] least fan flow through the electronics of each module, at any valve "
        "positions (requirement 6; checked with thrusters.model = 'plenum')",
    )
    min_margin: Float = Field(1.0, gt=0, le=100, description="authority / peak disturbance")
    step_settle_factor: Float = Field(
        1.5, ge=1, le=100, description="design target: step settling within this x bang-bang time"
    )
    step_overshoot_fraction: Float = Field(
        0.05, ge=0, le=1, description="design target: step overshoot as a share of the step"
    )


class SimulationSettings(Section):
    """Closed-loop runs (``middeck run``)."""

    duration_s: Float = Field(420.0, gt=0.0, le=1e8, description="[s]")
    dt_s: Float = Field(0.1, gt=0.0, le=10.0, description="[s] fixed integration step")
    seed: Int = Field(0, ge=0, le=2**63 - 1, description="noise seed")
    record_every: Int = Field(1, ge=1, le=10**7, description="record every k-th step")
    jet_update: Literal["step", "stage"] = Field(
        "step",
        description="jets once per step, extrapolated to the RK4 stages (second order, about "
        "three times cheaper), or evaluated at every stage",
    )

    @model_validator(mode="after")
    def _multiple(self):
        steps = _check_steps(self.duration_s, self.dt_s)
        if steps // self.record_every + 1 > MAX_RECORDED:
            raise _KeyedError(
                "record_every",
                f"{steps} steps recorded every {self.record_every} would keep "
                f"{steps // self.record_every + 1} samples; at most {MAX_RECORDED:.0e} (raise "
                "record_every)",
            )
        return self

    @property
    def steps(self) -> int:
        return round(self.duration_s / self.dt_s)


# --------------------------------------------------------------------------- reaction wheels
# Issue 17 (thesis requirement 3). One block: the [wheels] section and its cross-checks against
# the free-flyer and the step (called from Scenario). Physics in middeck.core.wheels.
class Wheel(Section):
    """One reaction wheel of the free-flyer (balanced rotor, speed relative to the body)."""

    name: Str = Field(description="wheel name")
    axis_D: Vec3 = Field(description="spin axis in D (normalised)")
    spin_inertia_kg_m2: Float = Field(
        gt=0.0, le=1.0, description="[kg m^2] rotor inertia about its spin axis, J"
    )
    torque_limit_Nm: Float = Field(gt=0.0, le=10.0, description="[N m] motor torque limit")
    speed_limit_rad_s: Float = Field(
        gt=0.0, le=1e4, description="[rad/s] speed limit relative to the body (6000 rpm = 628.3)"
    )
    viscous_friction_Nms: Float = Field(
        0.0, ge=0.0, le=1.0, description="[N m s/rad] viscous friction b: torque -b Omega"
    )
    coulomb_friction_Nm: Float = Field(
        0.0, ge=0.0, le=1.0, description="[N m] Coulomb friction c: torque -c sign(Omega)"
    )
    coulomb_smoothing_rad_s: Float = Field(
        1.0,
        ge=0.0,
        le=1e3,
        description="[rad/s] below this speed friction is linear through zero (0: exact sign)",
    )
    initial_speed_rad_s: Float = Field(0.0, description="[rad/s] speed at release")

    @field_validator("axis_D")
    @classmethod
    def _normalise(cls, v):
        return _unit(v, "axis_D")

    @model_validator(mode="after")
    def _speed(self):
        if abs(self.initial_speed_rad_s) > self.speed_limit_rad_s:
            raise _KeyedError(
                "initial_speed_rad_s",
                f"must be within +-speed_limit_rad_s = {self.speed_limit_rad_s} "
                f"(got {self.initial_speed_rad_s})",
            )
        return self


class WheelProfileTerm(Section):
    """One term of the experiment's wheel torque profile, acting for start_s <= t < stop_s."""

    kind: Literal["step", "sine", "chirp"] = Field(
        description="constant A; A sin(2 pi f tau + phase); or a linear chirp from "
        "frequency_hz to end_frequency_hz over [start_s, stop_s) (tau = t - start_s)"
    )
    wheel: Str = Field(description="name of the wheel it drives")
    amplitude_Nm: Float = Field(ge=-10.0, le=10.0, description="[N m] amplitude A")
    start_s: Float = Field(0.0, ge=0.0, le=1e8, description="[s] first instant")
    stop_s: Float | None = Field(
        None, gt=0.0, le=1e8, description="[s] end, exclusive (default: never; a chirp needs it)"
    )
    frequency_hz: Float = Field(0.0, ge=0.0, le=1e3, description="[Hz] sine or chirp start")
    end_frequency_hz: Float = Field(0.0, ge=0.0, le=1e3, description="[Hz] chirp end")
    phase_deg: Float = Field(0.0, ge=-360.0, le=360.0, description="[deg] phase at start_s")

    @model_validator(mode="after")
    def _window(self):
        if self.stop_s is not None and self.stop_s <= self.start_s:
            raise _KeyedError("stop_s", f"must be after start_s = {self.start_s}")
        if self.kind == "chirp" and self.stop_s is None:
            raise _KeyedError("stop_s", "a chirp needs stop_s (its sweep ends there)")
        return self


class WheelTable(Section):
    """A tabulated torque command per wheel; zero outside its time range."""

    csv: Str | None = Field(
        None, description="CSV file (time_s, then one column per wheel name), read at load time"
    )
    source: Str = Field("inline", description="where the table is from")
    time_s: list[Float] = Field(default_factory=list, description="[s] knots, increasing")
    columns: list[Str] = Field(default_factory=list, description="wheel name of each column")
    torque_Nm: list[list[Float]] = Field(
        default_factory=list, description="[N m] one row per knot, one value per column"
    )
    interpolation: Literal["linear", "hold"] = Field(
        "linear", description="linear between knots, or hold each row to the next knot"
    )

    @model_validator(mode="after")
    def _shape(self):
        if self.csv is not None:
            raise _KeyedError("csv", "a CSV table needs a scenario file to be relative to")
        t = self.time_s
        if not t:
            raise _KeyedError("time_s", "a table needs at least one row")
        if any(b <= a for a, b in zip(t, t[1:], strict=False)):
            raise _KeyedError("time_s", "knot times must increase strictly")
        if len(self.torque_Nm) != len(t):
            raise _KeyedError("torque_Nm", f"needs {len(t)} rows, one per knot")
        for i, row in enumerate(self.torque_Nm):
            if len(row) != len(self.columns):
                raise _KeyedError(f"torque_Nm[{i}]", f"needs {len(self.columns)} values")
        if len(set(self.columns)) != len(self.columns):
            raise _KeyedError("columns", "each wheel may have one column only")
        return self


class WheelExperiment(Section):
    """The experiment's wheel torque profile: terms add, and a table adds to them."""

    terms: list[WheelProfileTerm] = Field(
        default_factory=list, description="steps, sines and chirps"
    )
    table: WheelTable | None = Field(None, description="tabulated torques (inline or CSV)")


class WheelManagement(Section):
    """Momentum management: dump the wheels' momentum with pure thruster torque."""

    form: Literal["off", "proportional", "impulse"] = Field(
        "proportional",
        description="tau_w = -K (h - h_target) while |h - h_target| > threshold; or Basilisk's "
        "impulse: -(|e| - release) e/|e| spread over control periods",
    )
    gain_per_s: Float = Field(0.05, ge=0.0, le=100.0, description="[1/s] K of the proportional law")
    threshold_Nms: Float = Field(
        5e-3, ge=0.0, le=100.0, description="[N m s] |h - h_target| that starts dumping"
    )
    release_Nms: Float = Field(
        2.5e-3,
        ge=0.0,
        le=100.0,
        description="[N m s] |h - h_target| where dumping stops (impulse: dumps down to it)",
    )
    target_D_Nms: Vec3 = Field((0.0, 0.0, 0.0), description="[N m s] momentum target in D")
    max_torque_fraction: Float = Field(
        0.5,
        gt=0.0,
        le=1.0,
        description="share of the thrusters' pure-torque authority per axis dumping may use",
    )
    off_periods: Int = Field(
        0,
        ge=0,
        le=10000,
        description="impulse form: control periods at rest after each dumping period "
        "(on-fraction 1/(1 + off_periods); Basilisk maxCounterValue)",
    )

    @model_validator(mode="after")
    def _levels(self):
        if self.release_Nms > self.threshold_Nms:
            raise _KeyedError(
                "release_Nms", f"must not exceed threshold_Nms = {self.threshold_Nms}"
            )
        if self.form == "proportional" and self.gain_per_s <= 0.0:
            raise _KeyedError("gain_per_s", "the proportional law needs a gain > 0")
        return self


class WheelRequirements(Section):
    """Wheel requirements (issue 17): speed within limit, dumping margin, time to dump."""

    min_dumping_margin: Float = Field(
        1.0,
        gt=0.0,
        le=100.0,
        description="(pure-torque authority - peak disturbance torque) / dumping need, per axis",
    )
    max_dump_time_s: Float | None = Field(
        None, gt=0.0, le=1e7, description="[s] longest time allowed to empty a full wheel"
    )


class Wheels(Section):
    """Reaction wheels on the free-flyer and who does what (issue 17; docs/wheels.md)."""

    enabled: Bool = Field(False, description="wheels installed")
    mode: Literal["experiment", "attitude_control"] = Field(
        "experiment",
        description="wheels follow the profile and the thrusters hold position and attitude; "
        "or the attitude channels command the wheels and the thrusters hold position",
    )
    units: list[Wheel] = Field(default_factory=list, max_length=16, description="the wheels")
    management: WheelManagement = WheelManagement()
    experiment: WheelExperiment = WheelExperiment()
    requirements: WheelRequirements = WheelRequirements()

    @model_validator(mode="after")
    def _names(self):
        names = [u.name for u in self.units]
        if len(set(names)) != len(names):
            raise _KeyedError("units", "wheel names must be unique")
        if self.enabled and not names:
            raise _KeyedError("units", "enabled wheels need at least one [[wheels.units]]")
        for i, t in enumerate(self.experiment.terms):
            if t.wheel not in names:
                raise _KeyedError(
                    f"experiment.terms[{i}].wheel", f"unknown wheel {t.wheel!r}; allowed: {names}"
                )
        table = self.experiment.table
        if table is not None:
            for i, c in enumerate(table.columns):
                if c not in names:
                    raise _KeyedError(
                        f"experiment.table.columns[{i}]", f"unknown wheel {c!r}; allowed: {names}"
                    )
        return self


def _wheels_fit(s):
    """Cross-checks of [wheels] against the free-flyer and the step (called by Scenario)."""
    w = s.wheels
    inertia = s.freeflyer.inertia_matrix.copy()
    for i, u in enumerate(w.units):
        a = np.asarray(u.axis_D)
        inertia -= u.spin_inertia_kg_m2 * np.outer(a, a)
        if np.linalg.eigvalsh(inertia).min() <= 0.0:
            raise _KeyedError(
                f"wheels.units[{i}].spin_inertia_kg_m2",
                "the rotors' spin inertia must stay below the free-flyer's inertia about their "
                "axes (freeflyer.inertia_kg_m2 includes the rotors)",
            )
        if u.coulomb_smoothing_rad_s > 0 and u.coulomb_friction_Nm > 0:
            # RK4 on the linear friction zone is stable for lambda dt < 2.78
            lam = (u.coulomb_friction_Nm / u.coulomb_smoothing_rad_s) / u.spin_inertia_kg_m2
            if lam * s.simulation.dt_s > 2.5:
                least = u.coulomb_friction_Nm * s.simulation.dt_s / (2.5 * u.spin_inertia_kg_m2)
                raise _KeyedError(
                    f"wheels.units[{i}].coulomb_smoothing_rad_s",
                    f"too narrow for the step dt_s = {s.simulation.dt_s}: the friction zone is "
                    f"stiff; use at least {least:.3g} rad/s (or 0 for the exact sign)",
                )
    return s


class EnvelopeTable(BaseModel):
    """The operating envelope that ``middeck verify`` searches: dotted scenario keys as
    dimensions and a few settings (:mod:`middeck.verification.envelope`). Its dimensions are checked
    against the scenario by ``middeck check`` and ``middeck verify``."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)


class Scenario(Section):
    """A complete middeck scenario. Build one with :func:`middeck.preset` or
    :func:`middeck.load_scenario`; derive variants with :meth:`with_overrides`."""

    name: Text = Field("custom", max_length=200, description="scenario name")
    description: Text = Field("", max_length=2000, description="one line about the scenario")
    orbit: Orbit = Orbit()
    host: Host = Host()
    cabin: Cabin = Cabin()
    freeflyer: FreeFlyer = FreeFlyer()
    disturbances: Disturbances = Disturbances()
    survey: SurveySettings = SurveySettings()
    thrusters: Thrusters = Thrusters()
    allocation: Allocation = Allocation()
    control: Control = Control()
    sensor: Sensor = Sensor()
    requirements: Requirements = Requirements()
    simulation: SimulationSettings = SimulationSettings()
    wheels: Wheels = Wheels()
    envelope: EnvelopeTable | None = Field(
        None, description="the operating envelope that middeck verify searches"
    )

    @model_validator(mode="after")
    def _wheels(self):
        return _wheels_fit(self)

    @model_validator(mode="after")
    def _gyroscopic_with_wheels(self):
        # The body's Euler term is -omega x (I omega + h): the rigid body's part and the wheels'
        # part of one momentum. Without the first the two are not a body (momentum drifts).
        if self.wheels.enabled and not self.disturbances.flyer_gyroscopic.enabled:
            raise _KeyedError(
                "disturbances.flyer_gyroscopic.enabled",
                "must be true while wheels.enabled is true: the Euler term -omega x (I omega + h) "
                "of a body with wheels keeps its rigid and wheel parts together (switch the "
                "wheels off to study the free-flyer without its own gyroscopic term)",
            )
        return self

    @model_validator(mode="after")
    def _jets_outside(self):
        jets = self.disturbances.air_jets
        r = self.freeflyer.radius_m
        for table, items in (("fans", jets.fans), ("extra_jets", jets.extra_jets)):
            for i, j in enumerate(items):
                if float(np.linalg.norm(j.position_m)) < r:
                    unit = "position_C_m" if j.position_C_m is not None else "position_C_in"
                    raise _KeyedError(
                        f"disturbances.air_jets.{table}[{i}].{unit}",
                        f"the nozzle of {j.name!r} is inside the free-flyer at its "
                        f"home point (within freeflyer.radius_m = {r} m)",
                    )
        return self

    @model_validator(mode="after")
    def _masses(self):
        if self.host.mass_kg <= self.freeflyer.mass_kg:
            raise _KeyedError(
                "host.mass_kg",
                f"the host ({self.host.mass_kg:g} kg) must be heavier than the free-flyer it "
                f"carries (freeflyer.mass_kg = {self.freeflyer.mass_kg:g} kg)",
            )
        return self

    @model_validator(mode="after")
    def _targets_in_cabin(self):
        for i, w in enumerate(self.control.waypoints):
            if self.cabin.outside(w.position_C_m):
                raise _KeyedError(
                    f"control.waypoints[{i}].position_C_m",
                    f"{_vec(w.position_C_m)} m is outside the cabin box {self.cabin.box_text()} "
                    "(cabin.box_min_C_m to cabin.box_max_C_m)",
                )
        return self

    @model_validator(mode="after")
    def _cooling(self):
        if self.requirements.min_cooling_flow_m3_s is not None and self.thrusters.model != "plenum":
            raise _KeyedError(
                "requirements.min_cooling_flow_m3_s",
                "the cooling flow is an output of the air system: it needs "
                "thrusters.model = 'plenum' (the force table has no flow)",
            )
        return self

    @model_validator(mode="after")
    def _thesis_drive(self):
        if self.control.drive == "thesis_voltage":
            single = [u.name for u in self.thrusters.units if u.kind == "single"]
            if single:
                raise _KeyedError(
                    "control.drive",
                    f"the thesis voltage drive needs T-nozzles; {single} are single nozzles: "
                    "use 'valve_servo'",
                )
        return self

    @model_validator(mode="after")
    def _rates(self):
        dt = self.simulation.dt_s
        ratio = 1.0 / (self.control.rate_hz * dt)
        if ratio < 1.0 - 1e-9:
            raise _KeyedError(
                "control.rate_hz",
                f"controller rate {self.control.rate_hz} Hz is "
                f"faster than the step (dt_s = {dt} s)",
            )
        if abs(ratio - round(ratio)) > 1e-6:
            raise _KeyedError(
                "control.rate_hz",
                f"the controller period must be a whole number of steps (dt_s = {dt} s)",
            )
        if self.sensor.rate_hz is not None:
            r = 1.0 / (self.sensor.rate_hz * dt)
            if r < 1.0 - 1e-9 or abs(r - round(r)) > 1e-6:
                raise _KeyedError(
                    "sensor.rate_hz",
                    f"the sensor period must be a whole number of steps (dt_s = {dt} s)",
                )
        lat = self.sensor.latency_s / dt
        if abs(lat - round(lat)) > 1e-6:
            raise _KeyedError("sensor.latency_s", f"must be a whole number of steps (dt_s = {dt})")
        return self

    @model_validator(mode="after")
    def _models(self):
        from .checks import run

        run(self)
        return self

    def with_overrides(self, overrides: dict) -> Scenario:
        """A new scenario with dotted-path overrides applied, e.g. ``{"orbit.altitude_km": 300}``.

        Values are validated like a file; a bad value raises :class:`ScenarioError`.
        """
        from pydantic import ValidationError

        from .errors import ScenarioError, first_error
        from .keys import apply_overrides

        data = apply_overrides(self.to_dict(), overrides)
        try:
            return type(self).model_validate(data)
        except ValidationError as exc:
            raise first_error(exc, type(self), data) from None
        except RecursionError:
            raise ScenarioError(self.name, "nested too deep") from None

    def to_dict(self) -> dict:
        """Plain nested dict of every value (None entries dropped), as in the TOML file."""
        return self.model_dump(mode="json", exclude_none=True)

    def to_toml(self) -> str:
        """The full scenario as TOML text that ``middeck check`` accepts."""
        from .toml_out import dump_toml

        return dump_toml(self.to_dict(), type(self))
