"""The thrusters: units, force table, motors, noise and the air system (MODEL.md 13)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from ...data.thesis import DICE_THRUSTERS
from ...data.thesis import TABLE_D7_G as _TABLE_D7
from ...data.thesis import TABLE_D10_CM as _TABLE_CM
from ...data.thesis import TABLE_D10_G as _TABLE_G
from .base import Bool, Float, Int, Section, Str, Text, Vec3, _bounded, _KeyedError, _unit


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
