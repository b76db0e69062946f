"""Reaction wheels on the free-flyer: dynamics, limits, torque profiles and momentum management.

Thesis requirement 3 asks the stationkeeping system to "provide additional torque for momentum
dumping of reaction wheels"; the thesis left it unstudied (section 6.2, item 5). This module holds
the physics and the control laws as pure pieces; the compiled functions (``*_kernel``) are what
the closed-loop kernel calls, each pinned to its numpy twin at 1e-12 in ``tests/test_wheels.py``.

Conventions
-----------
Wheel i spins about the unit axis ``a_i`` fixed in D. Its rotor has the spin-axis inertia ``J_i``
and turns at ``Omega_i`` **relative to the body** [rad/s]. The free-flyer's inertia ``I`` (the
scenario's ``freeflyer.inertia_kg_m2``) is that of the whole body *with the rotors locked*, so it
includes every rotor; ``I_s = I - sum_i J_i a_i a_i^T`` is the inertia without the rotors'
spin-axis inertia. ``u_i`` is the net axial torque on rotor i: motor torque plus friction. The
wheels' (relative) momentum is ``h = sum_i J_i Omega_i a_i``, in D, the quantity momentum
management drives (Basilisk's ``thrMomentumManagement`` uses the same ``J_s Omega g_s`` sum).

Rigid body with wheels, inertial rate ``omega`` of D (Hughes, *Spacecraft Attitude Dynamics*,
ch. 3, the gyrostat; Schaub and Junkins, *Analytical Mechanics of Space Systems*, section 4.5;
Basilisk's ``reactionWheelStateEffector`` for balanced wheels)::

    H = I omega + h = I_s omega + sum_i J_i (a_i . omega + Omega_i) a_i          (total, about CM)
    I_s omega_dot = tau_ext - omega x H - sum_i a_i u_i                          (body)
    J_i Omega_dot_i = u_i - J_i a_i . omega_dot                                  (rotor i)

In the middeck formulation (:mod:`middeck.engine.flyer`) the state is the rate of D relative to
the cabin C, ``omega_DC``, and ``omega_DI = omega_DC + omega_BI``; differentiating in D gives
``omega_DI_dot = omega_DC_dot + beta`` with ``beta = alpha_BI + omega_BI x omega_DC`` (all in D).
The flyer kernel already sums the per-source torques ``T = tau_ext - I beta - omega_DI x I
omega_DI`` with the *locked* inertia I. With wheels, substituting the rotor equation into the body
equation gives exactly::

    I_s omega_DC_dot = T + tau_w
    tau_w = - sum_i a_i u_i - omega_DI x h + sum_i J_i a_i (a_i . beta)
    Omega_dot_i = u_i / J_i - a_i . (omega_DC_dot + beta)

The last term of ``tau_w`` replaces the locked I in ``-I beta`` by I_s: a rotor's spin is not
carried along by the cabin's angular acceleration unless its motor does it. ``beta`` must be
built from the same enabled sources as T (see :func:`relative_rate_terms`). With no wheels,
``tau_w = 0`` and ``I_s = I``: the equations are the flyer kernel's unchanged.

Friction on rotor i (Basilisk's model without the Stribeck term)::

    f(Omega) = -(b Omega + c sign(Omega))             |Omega| >= omega_s, or omega_s = 0
    f(Omega) = -(b + c / omega_s) Omega               |Omega| < omega_s (linear through zero)

Motor: the command is clipped to ``+-u_max``; at or beyond the speed limit a command that would
spin the wheel further out is set to zero (Basilisk's ``ConfigureRWRequests``).

Assumptions and limitations
---------------------------
* Balanced rotors (no static or dynamic imbalance, no jitter) whose CM is on the free-flyer's CM
  budget: the wheels add no force and do not move the CM. Rotor transverse inertia is part of I.
* The rotor inertia J and the axes are constant; bearings are rigid.
* The motor torque is held over each control period (zero-order hold, as the thrusters are); the
  speed limit is applied with the speed at the start of the period, so a wheel may pass its limit
  by at most ``u_max T_c / J`` within one period. No power limit, no back-EMF droop of the torque
  limit with speed, no minimum torque, no Stribeck (breakaway) friction.
* Near zero speed the exact ``sign`` friction (``omega_s = 0``) chatters within about
  ``c dt / J`` of zero under a fixed-step integrator; a smoothing speed ``omega_s > 0`` avoids it
  (the linear zone's time constant ``J omega_s / c`` should exceed the step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from ..bundles.wheels import WheelParams

MODES = ("experiment", "attitude_control")
"""(a) wheels follow the profile, thrusters hold position and attitude; (b) the attitude channels
command the wheels, thrusters hold position."""
MODE_EXPERIMENT, MODE_ATTITUDE = 0, 1

MANAGEMENT_FORMS = ("off", "proportional", "impulse")
MGMT_OFF, MGMT_PROPORTIONAL, MGMT_IMPULSE = 0, 1, 2

PROFILE_KINDS = ("step", "sine", "chirp")
KIND_STEP, KIND_SINE, KIND_CHIRP = 0, 1, 2

# columns of a compiled profile row (see compile_profile)
(
    COL_KIND,
    COL_WHEEL,
    COL_K_START,
    COL_K_STOP,
    COL_T_START,
    COL_T_STOP,
    COL_AMPLITUDE,
    COL_F0,
    COL_F1,
    COL_PHASE,
) = range(10)
N_PROFILE_COLS = 10

# management state (one float array per run, carried across control periods)
MS_ACTIVE, MS_DH, MS_COUNTER = 0, 1, 4  # MS_DH .. MS_DH + 2: impulse left to deliver [N m s], D
N_MGMT_STATE = 5

EDGE_TOL = 1e-9
"""A profile edge within this many steps of a step instant counts as at that instant."""


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Management:
    """Momentum-management settings.

    Attributes
    ----------
    form : ``"off"``, ``"proportional"`` (``tau_w = -K (h - h_target)``) or ``"impulse"``
        (Basilisk's ``thrMomentumManagement`` request spread over control periods).
    gain : K [1/s] of the proportional law.
    threshold : [N m s] ``|h - h_target|`` above which dumping starts.
    release : [N m s] ``|h - h_target|`` below which the proportional law stops; the impulse form
        dumps down to it (Basilisk's ``hs_min``). ``0 <= release <= threshold``.
    target_D : (3,) [N m s] momentum target in D.
    torque_cap : (3,) [N m] per-axis caps on the dumping torque (see :func:`cap_torque`).
    off_periods : impulse form only: control periods without dumping after each dumping period
        (Basilisk's ``maxCounterValue``); the on-fraction is ``1 / (1 + off_periods)``.
    """

    form: str = "proportional"
    gain: float = 0.05
    threshold: float = 5e-3
    release: float = 2.5e-3
    target_D: tuple = (0.0, 0.0, 0.0)
    torque_cap: tuple = (math.inf, math.inf, math.inf)
    off_periods: int = 0

    def __post_init__(self):
        if self.form not in MANAGEMENT_FORMS:
            raise ValueError(f"management form must be one of {MANAGEMENT_FORMS}")
        if not 0.0 <= self.release <= self.threshold:
            raise ValueError("management needs 0 <= release <= threshold")
        if self.gain < 0 or self.off_periods < 0 or min(self.torque_cap) < 0:
            raise ValueError("gain, off_periods and torque caps must be >= 0")


def make_wheel_params(
    inertia,
    axes,
    spin_inertia,
    torque_limit,
    speed_limit,
    viscous=0.0,
    coulomb=0.0,
    smoothing=0.0,
    initial_speed=0.0,
    mode: str = "experiment",
    management: Management | None = None,
    profile: TorqueProfile | None = None,
    dt: float = 0.1,
    enabled: bool = True,
) -> WheelParams:
    """The kernel bundle from plain arrays (the scenario builder calls this).

    Parameters
    ----------
    inertia : (3, 3) [kg m^2] the free-flyer's inertia with the rotors locked, in D.
    axes : (W, 3) spin axes in D (normalised here).
    spin_inertia, torque_limit, speed_limit, viscous, coulomb, smoothing, initial_speed :
        (W,) or scalars, SI (see :class:`WheelParams`).
    mode : one of :data:`MODES`.
    management : :class:`Management` (default: proportional with its defaults).
    profile : :class:`TorqueProfile` for W wheels, or None.
    dt : [s] the step of the integer clock t = k dt.

    Raises
    ------
    ValueError if ``I_s`` is not positive definite (rotors heavier than the body allows).
    """
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    w = a.shape[0]
    a = a / np.linalg.norm(a, axis=-1, keepdims=True) if w else a

    def per_wheel(x):  # a writeable copy: read-only arrays would compile a second kernel
        return np.array(np.broadcast_to(np.asarray(x, dtype=float), (w,)), order="C")

    j = per_wheel(spin_inertia)
    inertia = np.asarray(inertia, dtype=float)
    i_s = spin_free_inertia(inertia, a, j)
    if np.linalg.eigvalsh(i_s).min() <= 0.0:
        raise ValueError(
            "the rotors' spin inertia leaves the body without inertia: I - sum J a a^T must be "
            "positive definite"
        )
    m = management if management is not None else Management()
    prof = profile if profile is not None else TorqueProfile(w)
    if prof.n_wheels != w:
        raise ValueError(f"the profile is for {prof.n_wheels} wheels, the set has {w}")
    rows, t_step, t_torque, hold = compile_profile(prof, dt)
    return WheelParams(
        enabled=bool(enabled),
        mode=MODES.index(mode),
        axes_D=np.array(a, order="C"),
        spin_inertia=j,
        torque_limit=per_wheel(torque_limit),
        speed_limit=per_wheel(speed_limit),
        viscous=per_wheel(viscous),
        coulomb=per_wheel(coulomb),
        smoothing=per_wheel(smoothing),
        initial_speed=per_wheel(initial_speed),
        pinv_D=np.ascontiguousarray(np.linalg.pinv(a.T) if w else np.zeros((0, 3))),
        inertia_s_D=np.ascontiguousarray(i_s),
        inv_inertia_s_D=np.ascontiguousarray(np.linalg.inv(i_s)),
        management=MANAGEMENT_FORMS.index(m.form),
        gain=float(m.gain),
        threshold=float(m.threshold),
        release=float(m.release),
        target_D=np.asarray(m.target_D, dtype=float).reshape(3).copy(),
        torque_cap_D=np.asarray(m.torque_cap, dtype=float).reshape(3).copy(),
        off_periods=int(m.off_periods),
        profile_rows=rows,
        table_step=t_step,
        table_torque=t_torque,
        table_hold=bool(hold),
        dt=float(dt),
    )


def initial_management_state() -> np.ndarray:
    """(N_MGMT_STATE,) zeros: not dumping, no impulse left, counter 0."""
    return np.zeros(N_MGMT_STATE)


# --------------------------------------------------------------------------- dynamics (numpy)
def spin_free_inertia(inertia, axes, spin_inertia) -> np.ndarray:
    """``I_s = I - sum_i J_i a_i a_i^T`` [kg m^2]: the body without the rotors' spin inertia.

    Parameters
    ----------
    inertia : (..., 3, 3) [kg m^2] with the rotors locked. axes : (W, 3) unit. spin_inertia :
    (W,) [kg m^2].
    """
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    j = np.asarray(spin_inertia, dtype=float).reshape(-1)
    return np.asarray(inertia, dtype=float) - np.einsum("i,ij,ik->jk", j, a, a)


def wheel_momentum(axes, spin_inertia, speed) -> np.ndarray:
    """``h = sum_i J_i Omega_i a_i`` [N m s] in D, for speeds (..., W) -> (..., 3)."""
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    return np.einsum("...i,i,ij->...j", np.asarray(speed, dtype=float), spin_inertia, a)


def total_momentum(inertia, axes, spin_inertia, omega, speed) -> np.ndarray:
    """``H = I omega + h`` [N m s] about the CM, in D (I with the rotors locked).

    omega : (..., 3) [rad/s] the inertial rate of D; speed : (..., W) [rad/s] relative.
    """
    return np.einsum("jk,...k->...j", inertia, omega) + wheel_momentum(axes, spin_inertia, speed)


def body_derivatives(inertia, axes, spin_inertia, omega, speed, u_net, tau_ext):
    """Exact rates of a rigid body with W balanced wheels, in the inertial-rate form.

    ``I_s omega_dot = tau_ext - omega x H - sum_i a_i u_i`` and
    ``Omega_dot_i = u_i / J_i - a_i . omega_dot`` (module notes; Hughes ch. 3).

    Parameters
    ----------
    inertia : (3, 3) [kg m^2] locked. axes : (W, 3). spin_inertia : (W,) [kg m^2].
    omega : (..., 3) [rad/s] inertial rate of D, in D. speed : (..., W) [rad/s] relative.
    u_net : (..., W) [N m] net axial torque on each rotor (motor plus friction).
    tau_ext : (..., 3) [N m] external torque about the CM, in D.

    Returns
    -------
    omega_dot (..., 3) [rad/s^2], speed_dot (..., W) [rad/s^2].
    """
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    j = np.asarray(spin_inertia, dtype=float).reshape(-1)
    omega = np.asarray(omega, dtype=float)
    u_net = np.asarray(u_net, dtype=float)
    h_tot = total_momentum(inertia, a, j, omega, speed)
    rhs = np.asarray(tau_ext, dtype=float) - np.cross(omega, h_tot) - u_net @ a
    i_s = spin_free_inertia(inertia, a, j)
    omega_dot = np.linalg.solve(i_s, rhs[..., None])[..., 0]
    return omega_dot, u_net / j - omega_dot @ a.T


def relative_rate_terms(axes, spin_inertia, omega_DC, omega_BI, alpha_BI, speed, u_net, oo_on=1.0):
    """The wheels' terms of the relative-rate equation, ``I_s omega_DC_dot = T + tau_w``.

    ``beta = alpha_BI + oo_on (omega_BI x omega_DC)``;
    ``tau_w = -sum_i a_i u_i - omega_DI x h + sum_i J_i a_i (a_i . beta)`` (module notes).

    Parameters
    ----------
    axes, spin_inertia : (W, 3), (W,).
    omega_DC : (..., 3) [rad/s] rate of D relative to C, in D.
    omega_BI : (..., 3) [rad/s] the host's (cabin's) inertial rate, in D components.
    alpha_BI : (..., 3) [rad/s^2] the host's angular acceleration in D components, summed over the
        *enabled* torque sources exactly as the flyer kernel's ``-I alpha_k`` terms are.
    speed, u_net : (..., W) [rad/s], [N m].
    oo_on : 1.0 if the ``orbital_offset`` source (which holds ``I (omega_DC x omega_BI)``) is on.

    Returns
    -------
    tau_w (..., 3) [N m] and beta (..., 3) [rad/s^2], both in D; then
    ``omega_DC_dot = I_s^-1 (T + tau_w)`` and ``Omega_dot = u / J - a . (omega_DC_dot + beta)``.
    """
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    j = np.asarray(spin_inertia, dtype=float).reshape(-1)
    omega_DC = np.asarray(omega_DC, dtype=float)
    omega_BI = np.asarray(omega_BI, dtype=float)
    beta = np.asarray(alpha_BI, dtype=float) + oo_on * np.cross(omega_BI, omega_DC)
    h = wheel_momentum(a, j, speed)
    omega_DI = omega_DC + omega_BI
    locked_minus_free = np.einsum("i,ij,ik->jk", j, a, a)  # I - I_s
    tau = (
        -np.asarray(u_net, dtype=float) @ a
        - np.cross(omega_DI, h)
        + np.einsum("jk,...k->...j", locked_minus_free, beta)
    )
    return tau, beta


def wheel_accelerations(axes, spin_inertia, u_net, omega_dot_DI) -> np.ndarray:
    """``Omega_dot_i = u_i / J_i - a_i . omega_DI_dot`` [rad/s^2], (..., W)."""
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    return (
        np.asarray(u_net, dtype=float) / np.asarray(spin_inertia)
        - np.asarray(omega_dot_DI, dtype=float) @ a.T
    )


def friction_torque(speed, viscous, coulomb, smoothing):
    """Bearing friction on a rotor [N m], opposing its speed relative to the body.

    ``-(b Omega + c sign Omega)`` outside the smoothing zone; ``-(b + c / omega_s) Omega`` inside
    ``|Omega| < omega_s`` (Basilisk's limit-cycle linearisation; continuous at ``omega_s``).
    With ``omega_s = 0`` the exact sign is used (``sign(0) = 0``). Broadcasts.
    """
    s = np.asarray(speed, dtype=float)
    b = np.asarray(viscous, dtype=float)
    c = np.asarray(coulomb, dtype=float)
    ws = np.asarray(smoothing, dtype=float)
    inside = np.abs(s) < ws
    slope = b + c / np.where(ws > 0, ws, 1.0)
    return np.where(inside, -slope * s, -(b * s + c * np.sign(s)))


def motor_torque(u_cmd, speed, torque_limit, speed_limit):
    """The motor torque a command gives [N m]: clipped to ``+-u_max``, and zero at or beyond the
    speed limit when it would spin the wheel further out (Basilisk ``ConfigureRWRequests``).
    Broadcasts."""
    u = np.clip(np.asarray(u_cmd, dtype=float), -np.asarray(torque_limit), torque_limit)
    s = np.asarray(speed, dtype=float)
    out = (np.abs(s) >= speed_limit) & (s * u >= 0.0)
    return np.where(out, 0.0, u)


# --------------------------------------------------------------------------- dynamics (compiled)
@nb.njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@nb.njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@nb.njit(cache=True)
def motor_torque_kernel(u_cmd, speed, torque_limit, speed_limit):
    """Compiled :func:`motor_torque` for one wheel."""
    u = min(max(u_cmd, -torque_limit), torque_limit)
    if abs(speed) >= speed_limit and speed * u >= 0.0:
        return 0.0
    return u


@nb.njit(cache=True)
def friction_torque_kernel(speed, viscous, coulomb, smoothing):
    """Compiled :func:`friction_torque` for one wheel."""
    if abs(speed) < smoothing:
        return -(viscous + coulomb / smoothing) * speed
    sgn = 1.0 if speed > 0.0 else (-1.0 if speed < 0.0 else 0.0)
    return -(viscous * speed + coulomb * sgn)


# The ``*_arrays`` functions take arrays and numbers, not the bundle: numba reference-counts
# every array of a tuple argument at each call, which the closed-loop kernel's stages would pay
# four times a step. The ``*_kernel(p, ...)`` forms call them with the bundle's arrays.
@nb.njit(cache=True)
def rotor_torques_arrays(viscous, coulomb, smoothing, u_motor, speed, out):
    """``out_i = u_motor_i + f_i(Omega_i)`` [N m]: the net axial torque on each rotor."""
    for i in range(out.size):
        out[i] = u_motor[i] + friction_torque_kernel(speed[i], viscous[i], coulomb[i], smoothing[i])


@nb.njit(cache=True)
def rotor_torques_kernel(p, u_motor, speed, out):
    """:func:`rotor_torques_arrays` with the bundle's friction coefficients."""
    rotor_torques_arrays(p.viscous, p.coulomb, p.smoothing, u_motor, speed, out)


@nb.njit(cache=True)
def wheel_momentum_arrays(axes, spin_inertia, speed):
    """Compiled :func:`wheel_momentum`: ``h`` [N m s] in D as a 3-tuple."""
    h0 = 0.0
    h1 = 0.0
    h2 = 0.0
    for i in range(spin_inertia.size):
        js = spin_inertia[i] * speed[i]
        h0 += js * axes[i, 0]
        h1 += js * axes[i, 1]
        h2 += js * axes[i, 2]
    return (h0, h1, h2)


@nb.njit(cache=True)
def wheel_momentum_kernel(p, speed):
    """:func:`wheel_momentum_arrays` of a bundle."""
    return wheel_momentum_arrays(p.axes_D, p.spin_inertia, speed)


@nb.njit(cache=True)
def relative_rate_terms_arrays(
    axes, spin_inertia, omega_DC, omega_BI, alpha_BI, oo_on, speed, u_net
):
    """Compiled :func:`relative_rate_terms`: ``(tau_w, beta)`` as 3-tuples in D.

    ``omega_DC``, ``omega_BI``, ``alpha_BI`` are 3-tuples in D; ``speed``, ``u_net`` (W,).
    """
    wbxw = _cross(omega_BI, omega_DC)
    beta = (
        alpha_BI[0] + oo_on * wbxw[0],
        alpha_BI[1] + oo_on * wbxw[1],
        alpha_BI[2] + oo_on * wbxw[2],
    )
    h = wheel_momentum_arrays(axes, spin_inertia, speed)
    w_di = (omega_DC[0] + omega_BI[0], omega_DC[1] + omega_BI[1], omega_DC[2] + omega_BI[2])
    gyro = _cross(w_di, h)
    t0 = -gyro[0]
    t1 = -gyro[1]
    t2 = -gyro[2]
    for i in range(spin_inertia.size):
        a = (axes[i, 0], axes[i, 1], axes[i, 2])
        c = spin_inertia[i] * _dot(a, beta) - u_net[i]
        t0 += c * a[0]
        t1 += c * a[1]
        t2 += c * a[2]
    return (t0, t1, t2), beta


@nb.njit(cache=True)
def relative_rate_terms_kernel(p, omega_DC, omega_BI, alpha_BI, oo_on, speed, u_net):
    """:func:`relative_rate_terms_arrays` of a bundle."""
    return relative_rate_terms_arrays(
        p.axes_D, p.spin_inertia, omega_DC, omega_BI, alpha_BI, oo_on, speed, u_net
    )


@nb.njit(cache=True)
def wheel_accelerations_arrays(axes, spin_inertia, u_net, omega_dot_DI, out):
    """Compiled :func:`wheel_accelerations` into ``out`` (W,); ``omega_dot_DI`` a 3-tuple."""
    for i in range(spin_inertia.size):
        a = (axes[i, 0], axes[i, 1], axes[i, 2])
        out[i] = u_net[i] / spin_inertia[i] - _dot(a, omega_dot_DI)


@nb.njit(cache=True)
def wheel_accelerations_kernel(p, u_net, omega_dot_DI, out):
    """:func:`wheel_accelerations_arrays` of a bundle."""
    wheel_accelerations_arrays(p.axes_D, p.spin_inertia, u_net, omega_dot_DI, out)


@nb.njit(cache=True)
def apply_inverse_inertia_kernel(p, torque):
    """``I_s^-1 torque`` for a 3-tuple torque in D."""
    m = p.inv_inertia_s_D
    return (
        m[0, 0] * torque[0] + m[0, 1] * torque[1] + m[0, 2] * torque[2],
        m[1, 0] * torque[0] + m[1, 1] * torque[1] + m[1, 2] * torque[2],
        m[2, 0] * torque[0] + m[2, 1] * torque[1] + m[2, 2] * torque[2],
    )


# --------------------------------------------------------------------------- profiles
@dataclass(frozen=True)
class ProfileComponent:
    """One term of an experiment's wheel torque profile [N m], active for start <= t < stop.

    * ``step``: ``A``;
    * ``sine``: ``A sin(2 pi f (t - start) + phase)``;
    * ``chirp``: ``A sin(2 pi (f0 tau + (f1 - f0) tau^2 / (2 T)) + phase)``, ``tau = t - start``,
      ``T = stop - start`` (a linear sweep from f0 to f1 Hz; stop must be finite).

    Attributes
    ----------
    kind : one of :data:`PROFILE_KINDS`. wheel : index of the wheel it drives.
    amplitude : A [N m]. start, stop : [s]. frequency, end_frequency : f0, f1 [Hz].
    phase : [rad].
    """

    kind: str
    wheel: int
    amplitude: float
    start: float = 0.0
    stop: float = math.inf
    frequency: float = 0.0
    end_frequency: float = 0.0
    phase: float = 0.0

    def __post_init__(self):
        if self.kind not in PROFILE_KINDS:
            raise ValueError(f"profile kind must be one of {PROFILE_KINDS}")
        if not self.stop > self.start:
            raise ValueError("a profile component needs stop > start")
        if self.kind == "chirp" and not math.isfinite(self.stop):
            raise ValueError("a chirp needs a finite stop")


@dataclass(frozen=True)
class TorqueTable:
    """A tabulated torque command per wheel (from a CSV file, for example).

    Attributes
    ----------
    time : (N,) [s] strictly increasing knots. torque : (N, W) [N m].
    hold : hold each row until the next knot (zero-order hold) instead of interpolating linearly.
        Outside ``[time[0], time[-1]]`` the table gives zero.
    """

    time: np.ndarray
    torque: np.ndarray
    hold: bool = False

    def __post_init__(self):
        t = np.asarray(self.time, dtype=float).reshape(-1)
        u = np.asarray(self.torque, dtype=float)
        u = u.reshape(t.size, -1) if u.size else np.zeros((t.size, 0))
        if t.size < 1 or np.any(np.diff(t) <= 0):
            raise ValueError("table times must increase strictly (at least one row)")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
            raise ValueError("the torque table holds a non-finite number")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "torque", u)


@dataclass(frozen=True)
class TorqueProfile:
    """An experiment's wheel torque commands over time: components plus an optional table."""

    n_wheels: int
    components: tuple[ProfileComponent, ...] = field(default_factory=tuple)
    table: TorqueTable | None = None

    def __post_init__(self):
        for c in self.components:
            if not 0 <= c.wheel < self.n_wheels:
                raise ValueError(f"profile component for wheel {c.wheel} of {self.n_wheels}")
        if self.table is not None and self.table.torque.shape[1] != self.n_wheels:
            raise ValueError("the torque table needs one column per wheel")


def first_step(t: float, dt: float) -> float:
    """The first step k with ``k dt >= t`` (within :data:`EDGE_TOL` steps); inf stays inf."""
    if not math.isfinite(t):
        return t
    return float(math.ceil(t / dt - EDGE_TOL))


def snap_steps(t, dt) -> np.ndarray:
    """Times [s] in steps ``t / dt``, snapped to the integer within :data:`EDGE_TOL`."""
    s = np.asarray(t, dtype=float) / dt
    r = np.round(s)
    return np.where(np.abs(s - r) <= EDGE_TOL, r, s)


def compile_profile(profile: TorqueProfile, dt: float):
    """The compact arrays the compiled evaluator takes.

    Returns
    -------
    rows (P, N_PROFILE_COLS), table_step (N,), table_torque (N, W), hold (bool). Each row holds
    ``kind, wheel, k_start, k_stop, start, stop, amplitude, f0, f1, phase`` with the edges as
    integer steps (:func:`first_step`); the table knots are in steps (:func:`snap_steps`).
    """
    rows = np.zeros((len(profile.components), N_PROFILE_COLS))
    for n, c in enumerate(profile.components):
        rows[n] = (
            PROFILE_KINDS.index(c.kind),
            c.wheel,
            first_step(c.start, dt),
            first_step(c.stop, dt),
            c.start,
            c.stop,
            c.amplitude,
            c.frequency,
            c.end_frequency,
            c.phase,
        )
    if profile.table is None:
        return rows, np.zeros(0), np.zeros((0, profile.n_wheels)), False
    tb = profile.table
    return (
        rows,
        np.ascontiguousarray(snap_steps(tb.time, dt)),
        np.ascontiguousarray(tb.torque),
        bool(tb.hold),
    )


def _component_value(kind, amplitude, f0, f1, phase, start, stop, t):
    tau = t - start
    if kind == "step":
        return amplitude * np.ones_like(t)
    if kind == "sine":
        return amplitude * np.sin(2.0 * np.pi * f0 * tau + phase)
    rate = (f1 - f0) / (stop - start)
    return amplitude * np.sin(2.0 * np.pi * (f0 * tau + 0.5 * rate * tau * tau) + phase)


def profile_torque(profile: TorqueProfile, k, dt: float) -> np.ndarray:
    """The profile's torque command per wheel [N m] at steps k (...,) -> (..., W), t = k dt.

    Components add; a component acts for ``first_step(start) <= k < first_step(stop)``. The table
    interpolates in steps between snapped knots (exact at a knot), zero outside its range.
    """
    k = np.asarray(k, dtype=float)
    t = k * dt
    out = np.zeros(k.shape + (profile.n_wheels,))
    for c in profile.components:
        on = (k >= first_step(c.start, dt)) & (k < first_step(c.stop, dt))
        v = _component_value(
            c.kind, c.amplitude, c.frequency, c.end_frequency, c.phase, c.start, c.stop, t
        )
        out[..., c.wheel] += np.where(on, v, 0.0)
    if profile.table is not None:
        s = snap_steps(profile.table.time, dt)
        u = profile.table.torque
        inside = (k >= s[0]) & (k <= s[-1])
        for w in range(profile.n_wheels):
            if profile.table.hold:
                idx = np.clip(np.searchsorted(s, k, side="right") - 1, 0, s.size - 1)
                v = u[idx, w]
            else:
                v = np.interp(k, s, u[:, w])
            out[..., w] += np.where(inside, v, 0.0)
    return out


@nb.njit(cache=True)
def profile_kernel(rows, table_step, table_torque, table_hold, k, dt, out):
    """Compiled :func:`profile_torque` at one integer step k into ``out`` (W,) [N m]."""
    for w in range(out.size):
        out[w] = 0.0
    kf = float(k)
    t = k * dt
    for n in range(rows.shape[0]):
        if kf < rows[n, COL_K_START] or kf >= rows[n, COL_K_STOP]:
            continue
        kind = int(rows[n, COL_KIND])
        amp = rows[n, COL_AMPLITUDE]
        tau = t - rows[n, COL_T_START]
        if kind == KIND_STEP:
            v = amp
        elif kind == KIND_SINE:
            v = amp * math.sin(2.0 * math.pi * rows[n, COL_F0] * tau + rows[n, COL_PHASE])
        else:
            f0 = rows[n, COL_F0]
            rate = (rows[n, COL_F1] - f0) / (rows[n, COL_T_STOP] - rows[n, COL_T_START])
            v = amp * math.sin(
                2.0 * math.pi * (f0 * tau + 0.5 * rate * tau * tau) + rows[n, COL_PHASE]
            )
        out[int(rows[n, COL_WHEEL])] += v
    m = table_step.size
    if m == 0 or kf < table_step[0] or kf > table_step[m - 1]:
        return
    lo = 0
    hi = m - 1
    while hi - lo > 1:  # table_step[lo] <= k < table_step[hi], or k on the last knot
        mid = (lo + hi) // 2
        if table_step[mid] <= kf:
            lo = mid
        else:
            hi = mid
    if m == 1 or kf >= table_step[m - 1]:
        for w in range(out.size):
            out[w] += table_torque[m - 1, w]
        return
    frac = 0.0 if table_hold else (kf - table_step[lo]) / (table_step[hi] - table_step[lo])
    for w in range(out.size):
        u0 = table_torque[lo, w]
        out[w] += u0 + frac * (table_torque[hi, w] - u0)


@nb.njit(cache=True)
def wheel_profile_kernel(p, k, out):
    """The profile of a :class:`WheelParams` at step k into ``out`` (W,)."""
    profile_kernel(p.profile_rows, p.table_step, p.table_torque, p.table_hold, k, p.dt, out)


# --------------------------------------------------------------------------- management (numpy)
def cap_torque(torque, cap) -> np.ndarray:
    """Scale a torque (..., 3) down, keeping its direction, into the octahedron
    ``sum_j |tau_j| / cap_j <= 1``.

    The octahedron is the convex hull of ``+-cap_j e_j``. With ``cap_j`` at most the thrusters'
    pure-torque authority about axis j, it lies inside the set of pure torques the thrusters can
    make (a convex set holding those six points), so the capped request is always achievable
    with zero net force. An infinite cap leaves its axis free; a zero cap on an axis the request
    needs gives zero.
    """
    tau = np.asarray(torque, dtype=float)
    cap = np.asarray(cap, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(tau == 0.0, 0.0, np.abs(tau) / cap)
    s = ratio.sum(axis=-1, keepdims=True)
    with np.errstate(divide="ignore"):
        scale = np.where(s > 1.0, 1.0 / s, 1.0)
    return tau * scale


def proportional_management(h, target, active, gain, threshold, release, cap):
    """The proportional law: ``tau_w = -K (h - h_target)`` while dumping, capped.

    Dumping starts when ``|h - h_target| > threshold`` and stops when it falls to ``release``
    (hysteresis; ``release = threshold`` gives the plain threshold).

    Parameters
    ----------
    h, target : (..., 3) [N m s] wheel momentum and its target, in D.
    active : (...,) bool, dumping in the previous control period.
    gain : K [1/s]. threshold, release : [N m s]. cap : (3,) [N m] (:func:`cap_torque`).

    Returns
    -------
    tau_w (..., 3) [N m] the torque to apply to the wheels (the rate of change of h it asks
    for), in D; the thrusters supply the same torque to the body (:func:`thruster_torque`).
    active (...,) bool.
    """
    e = np.asarray(h, dtype=float) - np.asarray(target, dtype=float)
    n = np.linalg.norm(e, axis=-1)
    on = (n > threshold) | (np.asarray(active, dtype=bool) & (n > release))
    tau = np.where(on[..., None], -gain * e, 0.0)
    return cap_torque(tau, cap), on


def impulse_management(h, target, state, threshold, release, cap, off_periods, ts):
    """Basilisk's impulse form: a momentum change spread over control periods.

    When not dumping and ``|e| > threshold`` (``e = h - h_target``), request the momentum
    change ``Delta H = -(|e| - release) e / |e|`` (``thrMomentumManagement``, with ``hs_min`` =
    release). Deliver it as a torque held over a control period, ``Delta H_left / T_c``
    capped by :func:`cap_torque`, then rest ``off_periods`` periods (``thrMomentumDumping``'s
    ``maxCounterValue``; on-fraction ``1 / (1 + off_periods)``), until all of it is delivered.
    The request is not revised while it is delivered, as in Basilisk.

    Parameters
    ----------
    h, target : (..., 3) [N m s]. state : (..., N_MGMT_STATE). threshold, release : [N m s].
    cap : (3,) [N m]. off_periods : int. ts : [s] control period.

    Returns
    -------
    tau_w (..., 3) [N m] for this period, and the new state.
    """
    h = np.asarray(h, dtype=float)
    st = np.array(state, dtype=float, copy=True)
    e = h - np.asarray(target, dtype=float)
    n = np.linalg.norm(e, axis=-1)
    start = (st[..., MS_ACTIVE] == 0.0) & (n > threshold)
    with np.errstate(invalid="ignore", divide="ignore"):
        request = -((n - release) / np.where(n > 0, n, 1.0))[..., None] * e
    dh = np.where(start[..., None], request, st[..., MS_DH : MS_DH + 3])
    counter = np.where(start, 0.0, st[..., MS_COUNTER])
    active = start | (st[..., MS_ACTIVE] != 0.0)
    fire = active & (counter <= 0.0)
    want = dh / ts
    tau = cap_torque(want, cap)
    full = np.all(tau == want, axis=-1)
    tau = np.where(fire[..., None], tau, 0.0)
    left = np.where(fire[..., None], dh - tau * ts, dh)
    done = fire & full
    st[..., MS_ACTIVE] = np.where(active & ~done, 1.0, 0.0)
    st[..., MS_DH : MS_DH + 3] = np.where((active & ~done)[..., None], left, 0.0)
    st[..., MS_COUNTER] = np.where(
        active & ~done, np.where(fire, float(off_periods), counter - 1.0), 0.0
    )
    return tau, st


def wheel_commands(mode, axes, pinv, u_profile, tau_att, tau_mgmt):
    """Who does what in a control period (the two modes), before the motor limits.

    ``A = [a_1 ... a_W]`` (3, W) and ``A^+`` its pseudo-inverse (W, 3).

    * management: the wheels get ``A^+ tau_mgmt`` (so ``h`` changes by ``A A^+ tau_mgmt``) and
      the thrusters add the same ``A A^+ tau_mgmt`` to the body as a pure torque, cancelling the
      wheels' reaction ``-A A^+ tau_mgmt``;
    * ``experiment``: the wheels also follow the profile; the thrusters take the attitude
      channels' torque ``tau_att``;
    * ``attitude_control``: the wheels make the attitude torque: ``-A^+ tau_att`` on the rotors
      gives ``A A^+ tau_att`` on the body; what they cannot make, ``(1 - A A^+) tau_att``, stays
      with the thrusters. A profile, if any, is added as in ``experiment``.

    Parameters
    ----------
    mode : index in :data:`MODES`. axes (W, 3), pinv (W, 3). u_profile : (..., W) [N m].
    tau_att, tau_mgmt : (..., 3) [N m] in D.

    Returns
    -------
    u_cmd (..., W) [N m] the wheel motor commands; tau_thr (..., 3) [N m] the torque the
    thrusters are asked for (with zero force added to the position channels' force).
    """
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    pinv = np.asarray(pinv, dtype=float).reshape(-1, 3)
    tau_att = np.asarray(tau_att, dtype=float)
    u_m = np.asarray(tau_mgmt, dtype=float) @ pinv.T
    tau_thr = u_m @ a
    u = np.asarray(u_profile, dtype=float) + u_m
    if mode == MODE_ATTITUDE:
        u_a = -tau_att @ pinv.T
        u = u + u_a
        tau_thr = tau_thr + tau_att + u_a @ a
    else:
        tau_thr = tau_thr + tau_att
    return u, tau_thr


def wheel_control(p: WheelParams, k, ts, tau_att, speed, mstate):
    """One control period of the wheels (numpy reference of :func:`wheel_control_kernel`).

    Profile at step k, momentum management, the mode's split, then the motor limits.

    Parameters
    ----------
    p : :class:`WheelParams`. k : (...,) int step. ts : [s] control period.
    tau_att : (..., 3) [N m] the attitude channels' torque in D. speed : (..., W) [rad/s].
    mstate : (..., N_MGMT_STATE).

    Returns
    -------
    u (..., W) [N m] motor torques to hold over the period; tau_thr (..., 3) [N m] the
    thrusters' torque request; tau_att_wheels (..., 3) [N m] the part of the attitude torque the
    wheels deliver after their limits (for the attitude channels' anti-windup; zero in
    ``experiment`` mode); the new mstate.
    """
    k = np.asarray(k)
    speed = np.asarray(speed, dtype=float)
    prof = _profile_from_params(p)
    u_prof = profile_torque(prof, k, p.dt)
    h = wheel_momentum(p.axes_D, p.spin_inertia, speed)
    mstate = np.array(mstate, dtype=float, copy=True)
    if p.management == MGMT_PROPORTIONAL:
        tau_m, on = proportional_management(
            h,
            p.target_D,
            mstate[..., MS_ACTIVE] != 0.0,
            p.gain,
            p.threshold,
            p.release,
            p.torque_cap_D,
        )
        mstate[..., MS_ACTIVE] = on.astype(float)
    elif p.management == MGMT_IMPULSE:
        tau_m, mstate = impulse_management(
            h, p.target_D, mstate, p.threshold, p.release, p.torque_cap_D, p.off_periods, ts
        )
    else:
        tau_m = np.zeros(h.shape)
    u_cmd, tau_thr = wheel_commands(p.mode, p.axes_D, p.pinv_D, u_prof, tau_att, tau_m)
    u = motor_torque(u_cmd, speed, p.torque_limit, p.speed_limit)
    u_open = u_prof + tau_m @ p.pinv_D.T
    if p.mode == MODE_ATTITUDE:
        tau_att_wheels = -(u - u_open) @ p.axes_D
    else:
        tau_att_wheels = np.zeros(tau_thr.shape)
    return u, tau_thr, tau_att_wheels, mstate


def _profile_from_params(p: WheelParams) -> TorqueProfile:
    """The :class:`TorqueProfile` a compiled bundle holds (rows back to components)."""
    comps = []
    for r in p.profile_rows:
        comps.append(
            ProfileComponent(
                kind=PROFILE_KINDS[int(r[COL_KIND])],
                wheel=int(r[COL_WHEEL]),
                amplitude=float(r[COL_AMPLITUDE]),
                start=float(r[COL_T_START]),
                stop=float(r[COL_T_STOP]),
                frequency=float(r[COL_F0]),
                end_frequency=float(r[COL_F1]),
                phase=float(r[COL_PHASE]),
            )
        )
    table = None
    if p.table_step.size:
        table = TorqueTable(p.table_step * p.dt, p.table_torque, p.table_hold)
    return TorqueProfile(p.spin_inertia.size, tuple(comps), table)


# --------------------------------------------------------------------------- management (compiled)
@nb.njit(cache=True)
def cap_torque_kernel(tau, cap):
    """Compiled :func:`cap_torque` for a 3-tuple."""
    s = 0.0
    for j in range(3):
        if tau[j] != 0.0:
            if cap[j] <= 0.0:
                return (0.0, 0.0, 0.0)
            s += abs(tau[j]) / cap[j]
    if s > 1.0:
        return (tau[0] / s, tau[1] / s, tau[2] / s)
    return tau


@nb.njit(cache=True)
def management_arrays(form, gain, threshold, release, target, cap, off_periods, h, ts, mstate):
    """Compiled management for one control period: the wheel torque ``tau_w`` (3-tuple, D).

    Proportional or impulse form by ``form`` (an index in :data:`MANAGEMENT_FORMS`; see
    :func:`proportional_management`, :func:`impulse_management`); ``mstate`` (N_MGMT_STATE,) is
    updated in place.
    """
    if form == MGMT_OFF:
        return (0.0, 0.0, 0.0)
    e = (h[0] - target[0], h[1] - target[1], h[2] - target[2])
    n = math.sqrt(_dot(e, e))
    if form == MGMT_PROPORTIONAL:
        on = n > threshold or (mstate[MS_ACTIVE] != 0.0 and n > release)
        mstate[MS_ACTIVE] = 1.0 if on else 0.0
        if not on:
            return (0.0, 0.0, 0.0)
        return cap_torque_kernel((-gain * e[0], -gain * e[1], -gain * e[2]), cap)
    # impulse form
    if mstate[MS_ACTIVE] == 0.0:
        if not n > threshold:
            return (0.0, 0.0, 0.0)
        c = -(n - release) / n
        mstate[MS_ACTIVE] = 1.0
        for j in range(3):
            mstate[MS_DH + j] = c * e[j]
        mstate[MS_COUNTER] = 0.0
    if mstate[MS_COUNTER] > 0.0:
        mstate[MS_COUNTER] -= 1.0
        return (0.0, 0.0, 0.0)
    want = (mstate[MS_DH] / ts, mstate[MS_DH + 1] / ts, mstate[MS_DH + 2] / ts)
    tau = cap_torque_kernel(want, cap)
    if tau[0] == want[0] and tau[1] == want[1] and tau[2] == want[2]:
        for j in range(N_MGMT_STATE):
            mstate[j] = 0.0
        return tau
    for j in range(3):
        mstate[MS_DH + j] -= tau[j] * ts
    mstate[MS_COUNTER] = float(off_periods)
    return tau


@nb.njit(cache=True)
def management_kernel(p, h, ts, mstate):
    """:func:`management_arrays` with a bundle's settings."""
    return management_arrays(
        p.management, p.gain, p.threshold, p.release, p.target_D, p.torque_cap_D, p.off_periods,
        h, ts, mstate,
    )  # fmt: skip


@nb.njit(cache=True)
def wheel_control_arrays(
    mode, axes, pinv, spin_inertia, torque_limit, speed_limit, form, gain, threshold, release,
    target, cap, off_periods, rows, table_step, table_torque, table_hold, dt, k, ts, tau_att,
    speed, mstate, u_out, work,
):  # fmt: skip
    """:func:`wheel_control_kernel` with the bundle's fields one by one (for the closed loop).

    Returns ``(tau_thr, tau_att_wheels, tau_m)``: the thrusters' torque request, the attitude
    torque the wheels deliver after their limits, and the management torque ``tau_w`` on the
    rotors (before the pseudo-inverse; zero while not dumping), 3-tuples [N m] in D.
    """
    nw = spin_inertia.size
    profile_kernel(rows, table_step, table_torque, table_hold, k, dt, work)
    h = wheel_momentum_arrays(axes, spin_inertia, speed)
    tau_m = management_arrays(
        form, gain, threshold, release, target, cap, off_periods, h, ts, mstate
    )
    thr0 = 0.0
    thr1 = 0.0
    thr2 = 0.0
    for i in range(nw):
        um = pinv[i, 0] * tau_m[0] + pinv[i, 1] * tau_m[1] + pinv[i, 2] * tau_m[2]
        work[i] += um
        thr0 += um * axes[i, 0]
        thr1 += um * axes[i, 1]
        thr2 += um * axes[i, 2]
    thr0 += tau_att[0]
    thr1 += tau_att[1]
    thr2 += tau_att[2]
    att0 = 0.0
    att1 = 0.0
    att2 = 0.0
    for i in range(nw):
        u = work[i]
        if mode == MODE_ATTITUDE:
            ua = -(pinv[i, 0] * tau_att[0] + pinv[i, 1] * tau_att[1] + pinv[i, 2] * tau_att[2])
            u += ua
            thr0 += ua * axes[i, 0]
            thr1 += ua * axes[i, 1]
            thr2 += ua * axes[i, 2]
        u_out[i] = motor_torque_kernel(u, speed[i], torque_limit[i], speed_limit[i])
        if mode == MODE_ATTITUDE:
            d = u_out[i] - work[i]
            att0 -= d * axes[i, 0]
            att1 -= d * axes[i, 1]
            att2 -= d * axes[i, 2]
    return (thr0, thr1, thr2), (att0, att1, att2), tau_m


@nb.njit(cache=True)
def wheel_control_kernel(p, k, ts, tau_att, speed, mstate, u_out, work):
    """One control period of the wheels: the hook the closed-loop controller calls.

    Parameters
    ----------
    p : :class:`WheelParams`. k : the global step (the profile clock t = k dt). ts : [s] the
    control period. tau_att : 3-tuple [N m], the attitude channels' torque in D.
    speed : (W,) [rad/s] wheel speeds now. mstate : (N_MGMT_STATE,) updated in place.
    u_out : (W,) receives the motor torques [N m] to hold over the period (after the limits).
    work : (W,) scratch.

    Returns
    -------
    ``(tau_thr, tau_att_wheels)``, 3-tuples [N m] in D: the torque the thrusters are asked for
    (zero force is added to the position channels' force) and the part of the attitude torque the
    wheels deliver after their limits (zero in ``experiment`` mode). See :func:`wheel_control`;
    the closed loop calls :func:`wheel_control_arrays`, which also returns the management torque.
    """
    thr, att, _ = wheel_control_arrays(
        p.mode, p.axes_D, p.pinv_D, p.spin_inertia, p.torque_limit, p.speed_limit, p.management,
        p.gain, p.threshold, p.release, p.target_D, p.torque_cap_D, p.off_periods, p.profile_rows,
        p.table_step, p.table_torque, p.table_hold, p.dt, k, ts, tau_att, speed, mstate, u_out,
        work,
    )  # fmt: skip
    return thr, att


# --------------------------------------------------------------------------- requirements
def momentum_capacity(axes, spin_inertia, speed_limit) -> np.ndarray:
    """(3,) [N m s] the largest wheel momentum along each D axis.

    ``sum_i J_i Omega_max,i |a_ij|``: every wheel at its limit, all adding along axis j.
    """
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    return np.einsum("i,ij->j", np.asarray(spin_inertia) * np.asarray(speed_limit), np.abs(a))


def peak_speed_fraction(speed, speed_limit, axis: int = -2) -> np.ndarray:
    """``max_t |Omega| / Omega_max`` per wheel, over ``axis`` (time) of speed (..., T, W).

    The wheel-speed requirement holds where this is at most 1.
    """
    return np.max(np.abs(np.asarray(speed, dtype=float)), axis=axis) / np.asarray(speed_limit)


def pure_torque_authority(b, f_max, f_min=None, directions=None) -> np.ndarray:
    """Largest pure torque [N m] (zero net force) the thrusters make along unit directions.

    ``max s`` subject to ``B f = [0; s d]`` within the bounds (a linear programme per direction,
    scipy HiGHS), the same programme as :func:`middeck.core.allocation.authority_signed` along
    an arbitrary direction. directions : (n, 3) in D (default: +x, +y, +z) -> (n,).
    """
    from scipy.optimize import linprog

    from .allocation import bounds

    b = np.asarray(b, dtype=float)
    m = b.shape[1]
    lo, hi = bounds(f_max, f_min, m)
    dirs = np.eye(3) if directions is None else np.asarray(directions, dtype=float).reshape(-1, 3)
    out = np.empty(dirs.shape[0])
    c = np.zeros(m + 1)
    c[-1] = -1.0
    box = list(zip(lo, hi, strict=True)) + [(0, None)]
    for n, d in enumerate(dirs):
        e = np.concatenate([np.zeros(3), d / np.linalg.norm(d)])
        res = linprog(
            c, A_eq=np.hstack([b, -e[:, None]]), b_eq=np.zeros(6), bounds=box, method="highs"
        )
        out[n] = max(float(res.x[-1]), 0.0) if res.status == 0 else 0.0
    return out


def dumping_torque_need(gain, capacity, target, cap=None) -> np.ndarray:
    """(3,) [N m] the proportional law's largest request per axis.

    ``K (capacity_j + |target_j|)``: the wheels full against the target; with ``cap`` given, no
    more than the cap (what the law may actually ask the thrusters for).
    """
    need = gain * (np.asarray(capacity, dtype=float) + np.abs(np.asarray(target, dtype=float)))
    return need if cap is None else np.minimum(need, np.asarray(cap, dtype=float))


def dumping_margin(authority, peak_disturbance, need) -> np.ndarray:
    """Per-axis margin ``(authority - peak disturbance) / dumping need``; >= 1 passes.

    authority : (3,) [N m] pure-torque authority of the thruster allocation.
    peak_disturbance : (3,) [N m] the largest disturbance torque the thrusters must also hold
    (in ``experiment`` mode, add the profile's torque). need : (3,) [N m]. An axis with no need
    has an infinite margin.
    """
    free = np.asarray(authority, dtype=float) - np.abs(np.asarray(peak_disturbance, dtype=float))
    need = np.asarray(need, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(need > 0, free / np.where(need > 0, need, 1.0), np.inf)


def dump_time(momentum, torque):
    """[s] time to remove a momentum [N m s] with a constant torque [N m]: ``|h| / tau``."""
    torque = np.asarray(torque, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(torque > 0, np.abs(momentum) / np.where(torque > 0, torque, 1.0), np.inf)


def dump_time_proportional(h0, release, gain, torque_max):
    """[s] time for the capped proportional law ``e_dot = -min(K e, tau_max)`` to bring ``|e|``
    from h0 to the release level.

    Saturated while ``K e > tau_max`` (a straight line at ``tau_max``), then exponential::

        e_s = tau_max / K
        t = (h0 - max(e_s, r)) / tau_max + ln(min(h0, e_s) / r) / K      (for h0 > r; 0 else)

    The second term is zero when ``r >= e_s``; ``r = 0`` takes forever.
    """
    h0 = np.asarray(h0, dtype=float)
    r = np.asarray(release, dtype=float)
    es = np.asarray(torque_max, dtype=float) / gain
    with np.errstate(divide="ignore"):
        lin = np.maximum(h0 - np.maximum(es, r), 0.0) / torque_max
        expo = np.log(np.maximum(np.minimum(h0, es), r) / r) / gain
    return np.where(h0 > r, lin + expo, 0.0)


def full_wheel_dump_time(spin_inertia, speed_limit, authority_along, disturbance_along=0.0):
    """[s] per wheel: the time to empty a full wheel (``J Omega_max``) with the pure torque left
    along its axis, ``J_i Omega_max,i / (authority_i - disturbance_i)`` (infinite if none left).

    authority_along : (W,) [N m] from :func:`pure_torque_authority` along each ``a_i``.
    """
    h_full = np.asarray(spin_inertia, dtype=float) * np.asarray(speed_limit, dtype=float)
    left = np.asarray(authority_along, dtype=float) - np.abs(disturbance_along)
    return dump_time(h_full, left)
