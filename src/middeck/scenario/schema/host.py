"""The host: its surfaces, attitude, mass and points (MODEL.md sections 5-9)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from .base import (
    Float,
    InertiaValue,
    Int,
    Section,
    Text,
    Vec3,
    _bounded,
    _check_inertia,
    _inertia_matrix,
    _KeyedError,
    _plausible,
    _triangle_message,
    _unit,
    breaks_triangle,
)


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

SURFACE_CODES = {
    "nose": 1,
    "-x": 1,
    "tail": 2,
    "+x": 2,
    "payload bay": 3,
    "cargo bay": 3,
    "+z": 3,
    "belly": 4,
    "-z": 4,
    "starboard": 5,
    "starboard side": 5,
    "+y": 5,
    "port": 6,
    "port side": 6,
    "-y": 6,
}
"""The names an attitude's surface code may be given by (case, '_' and '-' between words free)."""
_SURFACE_NAMES = {1: "nose", 2: "tail", 3: "payload bay", 4: "belly", 5: "starboard", 6: "port"}

SURFACE_HELP = (
    "1 nose (-x), 2 tail (+x), 3 payload bay (+z), 4 belly (-z), 5 starboard (+y), 6 port (-y)"
)


def _surface_code(value):
    """A surface given by its name (``belly``) or its code (4) -> the code."""
    if isinstance(value, str):
        name = " ".join(value.strip().lower().replace("_", " ").split())
        name = name.replace("payload-bay", "payload bay").replace("cargo-bay", "cargo bay")
        if name in SURFACE_CODES:
            return SURFACE_CODES[name]
        if name.isdigit():
            return int(name)
        raise ValueError(f"must be a surface by number or name: {SURFACE_HELP} (got {value!r})")
    return value


class Attitude(Section):
    """Host attitude mode (MODEL.md section 2)."""

    mode: Literal["lvlh", "lvlh_euler", "inertial"] = Field(
        "lvlh", description="surface pair in LVLH, Euler angles in LVLH, or inertial hold"
    )
    forward_surface: Int = Field(
        1,
        ge=1,
        le=6,
        description=f"surface facing the velocity (lvlh): {SURFACE_HELP}, or its name",
    )
    earth_surface: Int = Field(
        4, ge=1, le=6, description=f"surface facing the Earth (lvlh): {SURFACE_HELP}, or its name"
    )
    euler321_deg: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[deg] yaw, pitch, roll of B relative to O (within +-360)"
    )

    @field_validator("forward_surface", "earth_surface", mode="before")
    @classmethod
    def _surface_names(cls, v):
        return _surface_code(v)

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
                words = ", ".join(f"{i} {_SURFACE_NAMES[i]}" for i in allowed)
                raise _KeyedError(
                    "earth_surface",
                    f"surface {self.earth_surface} ({_SURFACE_NAMES[self.earth_surface]}) is not "
                    f"perpendicular to forward_surface {self.forward_surface} "
                    f"({_SURFACE_NAMES[self.forward_surface]}); allowed: {words}",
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
    cabin_anchor_structural_in: Vec3 | None = Field(
        None,
        description="[in] the host-fixed point that the cabin box, the jets' nozzles and the air "
        "field's frame are given relative to (default: the home point). Give it to move the "
        "home point within a cabin that stays where it is in the host",
    )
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

    @field_validator(
        "cm_structural_in", "cp_structural_in", "home_structural_in", "cabin_anchor_structural_in"
    )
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
        from ...core.constants import INCH

        v = getattr(self, f"{name}_structural_m")
        if v is not None:
            return np.asarray(v, dtype=float)
        return np.asarray(getattr(self, f"{name}_structural_in"), dtype=float) * INCH

    def anchor_offset_C_m(self) -> np.ndarray | None:
        """[m] the cabin anchor relative to the home point, in C (C is parallel to B), or None
        when the cabin items are given relative to the home point itself."""
        from ...core.constants import INCH

        if self.cabin_anchor_structural_in is None:
            return None
        anchor = np.asarray(self.cabin_anchor_structural_in, dtype=float) * INCH
        return anchor - self.point_m("home")

    @property
    def inertia_matrix(self) -> np.ndarray:
        return _inertia_matrix(self.inertia_kg_m2)
