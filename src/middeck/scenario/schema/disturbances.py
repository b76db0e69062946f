"""The disturbance sources' tables: drag, SRP, atmosphere, jets, air field (MODEL.md 10-11)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from ...data.thesis import DIURNAL_TABLE_30DEG as _DIURNAL
from .base import Bool, Float, Int, Section, Str, Text, Vec3, _bounded, _KeyedError, _unit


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
        from ...core.constants import INCH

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
