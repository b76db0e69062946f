"""The reaction wheels' builder: the wheels, their experiment profile and their budget."""

from __future__ import annotations

import math

import numpy as np

from ..quantities import budgets
from ..scenario.schema import Scenario
from .memo import builder
from .thrusters import THRUSTER_READS, axis_authority, deadband_wrench, wheel_authority_along


# --------------------------------------------------------------------------- reaction wheels
# --------------------------------------------------------------------------- reaction wheels
def wheel_profile(s: Scenario):
    """The experiment's :class:`~middeck.core.wheels.TorqueProfile` (wheels by index)."""
    from ..core.wheels import ProfileComponent, TorqueProfile, TorqueTable

    w = s.wheels
    names = [u.name for u in w.units]
    terms = tuple(
        ProfileComponent(
            kind=t.kind,
            wheel=names.index(t.wheel),
            amplitude=t.amplitude_Nm,
            start=t.start_s,
            stop=math.inf if t.stop_s is None else t.stop_s,
            frequency=t.frequency_hz,
            end_frequency=t.end_frequency_hz,
            phase=math.radians(t.phase_deg),
        )
        for t in w.experiment.terms
    )
    table = None
    tb = w.experiment.table
    if tb is not None:
        torque = np.zeros((len(tb.time_s), len(names)))
        for col, name in enumerate(tb.columns):
            torque[:, names.index(name)] = [row[col] for row in tb.torque_Nm]
        table = TorqueTable(np.asarray(tb.time_s, dtype=float), torque, tb.interpolation == "hold")
    return TorqueProfile(len(names), terms, table)


@builder("wheels", "freeflyer", "simulation.dt_s", *THRUSTER_READS, memo=False)
def wheel_params(s: Scenario):
    """The wheels' kernel bundle :class:`~middeck.core.wheels.WheelParams` of a scenario.

    The dumping torque caps are ``management.max_torque_fraction`` times the thrusters' pure-torque
    authority about each D axis (:func:`axis_authority`; zero with the thrusters off). With no
    wheels the bundle has W = 0 and ``inv_inertia_s`` equals the free-flyer's inverse inertia.
    """
    from ..core.wheels import Management, make_wheel_params

    w = s.wheels
    m = w.management
    if s.thrusters.enabled:
        cap = m.max_torque_fraction * axis_authority(s)[3:]
    else:
        cap = np.zeros(3)
    units = w.units
    return make_wheel_params(
        s.freeflyer.inertia_matrix,
        np.array([u.axis_D for u in units], dtype=float).reshape(-1, 3),
        [u.spin_inertia_kg_m2 for u in units],
        [u.torque_limit_Nm for u in units],
        [u.speed_limit_rad_s for u in units],
        viscous=[u.viscous_friction_Nms for u in units],
        coulomb=[u.coulomb_friction_Nm for u in units],
        smoothing=[u.coulomb_smoothing_rad_s for u in units],
        initial_speed=[u.initial_speed_rad_s for u in units],
        mode=w.mode,
        management=Management(
            form=m.form,
            gain=m.gain_per_s,
            threshold=m.threshold_Nms,
            release=m.release_Nms,
            target_D=tuple(m.target_D_Nms),
            torque_cap=tuple(float(c) for c in cap),
            off_periods=m.off_periods,
        ),
        profile=wheel_profile(s),
        dt=s.simulation.dt_s,
        enabled=w.enabled,
    )


@builder("wheels", "control.enabled", "freeflyer", "simulation.dt_s", *THRUSTER_READS, memo=False)
def loop_wheel_params(s: Scenario):
    """The wheels the closed loop flies (``ControlParams.wheels``).

    :func:`wheel_params` when ``wheels.enabled``, else a bundle with no wheels (W = 0, the
    kernel skips every wheel branch). With the controller off (or no thrusters) nothing can
    take the dumped momentum, so the dumping caps are zero: the wheels follow the profile, and
    momentum management asks for nothing.
    """
    from ..core.wheels import make_wheel_params

    if not s.wheels.enabled:
        return make_wheel_params(
            s.freeflyer.inertia_matrix, np.zeros((0, 3)), [], [], [], dt=s.simulation.dt_s,
            enabled=False,
        )  # fmt: skip
    p = wheel_params(s)
    if not (s.control.enabled and s.thrusters.enabled):
        p = p._replace(torque_cap_D=np.zeros(3))
    return p


def held_wheels(s: Scenario):
    """The wheels of a survey's drift (:func:`~middeck.engine.flyer.drift_kernel`): held at their
    initial speeds by their motors, so that the free-flyer feels only their gyroscopic torque
    ``-omega_DI x h``; None without wheels or when every initial speed is zero (h = 0: nothing to
    feel). A survey has no controller: no profile, no dumping."""
    from ..engine.flyer import WheelStage

    w = s.wheels
    if not w.enabled or not any(u.initial_speed_rad_s for u in w.units):
        return None
    p = wheel_params(s)
    n = p.spin_inertia.size
    return WheelStage(
        p.axes_D, p.spin_inertia, p.viscous, p.coulomb, p.smoothing, p.inv_inertia_s_D, np.zeros(n),
        p.initial_speed.copy(), np.zeros((4, n)), True,
    )  # fmt: skip


_ALONG_CACHE: dict[str, np.ndarray] = {}


def wheel_budget(s: Scenario, peak_torque_D=(0.0, 0.0, 0.0)) -> dict:
    """The wheels' static sizing numbers of a scenario
    (:func:`middeck.quantities.budgets.wheel_budget`):
    with the thrusters' pure-torque authority (zero with the thrusters off), along each wheel
    axis, and the dead band's wrench; ``peak_torque_D`` (3,) [N m] the peak disturbance torque
    per D axis the thrusters must also hold (from a run or a survey; in ``experiment`` mode add
    the profile's peak torque)."""
    authority = axis_authority(s)[3:] if s.thrusters.enabled else np.zeros(3)
    return budgets.wheel_budget(
        wheel_params(s), authority, wheel_authority_along(s), deadband_wrench(s), peak_torque_D
    )
