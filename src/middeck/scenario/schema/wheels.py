"""The reaction wheels, their experiment profile and their momentum management."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from .base import Bool, Float, Int, Section, Str, Vec3, _KeyedError, _unit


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
