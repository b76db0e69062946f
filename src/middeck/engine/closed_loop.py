"""The closed-loop 6-DOF run: sensor, six PID channels, allocation, valve servos, air thrusters and
the free-flyer, stepped together with a fixed step dt.

Within each step ``[t_k, t_k + dt)``, with ``t_k = k dt``:

1. the sensor samples the state at its own rate, with latency and noise;
2. at the controller rate the six PID channels, the reference generator and the allocator run and
   hold their outputs (zero-order hold);
3. the valve servos (or, in the thesis drive mode, the T(s) filters) set each motor's voltage,
   held over the step;
4. each valve moves exactly under that voltage (hard stops, no wind-up); the lagged thrust is
   integrated exactly for a quadratic target through the step's start, middle and end; the noise
   is drawn once per step and held. With the plenum model (``ActuatorParams.plenum``) the nozzle
   forces at the step's middle and end come from the air system's operating point at every
   valve's position there (all nozzles share the fans), solved afresh whenever a valve moved;
5. the free-flyer advances by RK4, each stage seeing the thrust and the host at its own instant.

Reaction wheels (``ControlParams.wheels``, docs/wheels.md) add to step 2 the wheels' control
period (:func:`middeck.core.wheels.wheel_control_arrays`: the experiment's profile at t = k dt,
momentum management, the mode's split and the motor limits), whose thruster torque request
replaces the attitude channels' torque in the allocation's wrench (a pure torque: the position
channels' force is unchanged); to step 5 the wheel speeds, integrated by the same RK4 stages
(:func:`middeck.engine.flyer.flyer_wheel_rhs`). The motor torques are held over the control
period. With no wheels the kernel runs as before: every wheel branch is skipped.

The kernel runs one run; :mod:`middeck.sim.run` loops over runs and time chunks.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..bundles.control import ControlParams  # noqa: F401
from ..bundles.thrusters import ActuatorParams  # noqa: F401
from ..core.air_system import (
    FAN_JET_CONTRACTION,
    FAN_THRUST_FACTOR,
    nozzle_areas_arrays,
    open_fraction_value,
    operating_point_arrays,
    pack_kernel_arrays,
    valve_for_force,
)
from ..core.allocation import box_qp_kernel, redistribute_into, scale_into
from ..core.control import pid_integrate, pid_update, reference_step
from ..core.sources import N_SOURCES
from ..core.thruster import ppoly_eval_lookup, valve_after
from ..core.wheels import MODE_ATTITUDE, wheel_control_arrays, wheel_momentum_arrays
from . import vec
from .flyer import (
    StageLoads,
    WheelStage,
    _pack,
    check_step,
    flyer_rhs,
    flyer_wheel_rhs,
    jets_at_arrays,
    outside_field,
    rk4_finish,
    stop_outside_field,
)

ALLOCATORS = ("scale", "redistribute", "bounded_lsq")
_SQRT2 = math.sqrt(2.0)
DRIVES = ("valve_servo", "thesis_voltage")

METRICS = np.dtype(
    [
        ("peak_speed", "f8"),  # [m/s] peak |v_FC_C|
        ("sum_sq_err", "f8"),  # [m^2] sum over steps of |r - reference|^2
        ("max_err", "f8"),  # [m] peak |r - reference|
        ("count", "f8"),  # steps accumulated
        ("settle_step", "f8"),  # last step outside the settle band (-1: none)
        ("overshoot", "f8"),  # [m] peak travel beyond the target along the latest move
        ("peak_dist_force", "f8", (3,)),  # [N] peak |total disturbance force| per axis, in C
        ("peak_dist_torque", "f8", (3,)),  # [N m] the same for the torque, in D
        ("peak_thrust", "f8"),  # [N] peak |thrust| over all thrusters
        ("saturated", "f8"),  # control periods with the allocation scaled down
        ("last_step", "f8"),  # last step integrated
        ("outside_field_steps", "f8"),  # steps ending with a shell point outside the air field
        ("first_outside_field", "f8"),  # first such step (-1: none)
    ]
)
"""Running metrics of a run, accumulated over every step: one record, fields by name."""


def new_metrics() -> np.ndarray:
    """A zeroed metrics record (an array of one :data:`METRICS` element)."""
    met = np.zeros(1, dtype=METRICS)
    met[0]["settle_step"] = -1.0
    met[0]["first_outside_field"] = -1.0
    return met


N_METRICS = 15

WHEEL_METRICS = np.dtype(
    [
        ("peak_hold_torque", "f8", (3,)),  # [N m] peak |torque the thrusters hold| per axis, D
        ("peak_momentum", "f8", (3,)),  # [N m s] peak |h| per axis, D
        ("peak_dump_torque", "f8", (3,)),  # [N m] peak |management torque| per axis, D
        ("dump_periods", "f8"),  # control periods with a dumping torque
        ("dump_events", "f8"),  # times dumping started
        ("periods", "f8"),  # control periods of the wheels
        ("dumping", "f8"),  # 1 while the latest period dumped
        ("peak_stray_force", "f8", (3,)),  # [N] peak |thrusters' force - command| while dumping, D
        ("sum_sq_stray_force", "f8"),  # [N^2] sum of |thrusters' force - command|^2 while dumping
        ("stray_steps", "f8"),  # steps of dumping periods
    ]
)
"""Running metrics of the wheels (one record). The torque the thrusters hold is, in
``experiment`` mode, the environment's torque plus the wheels' reaction on the body without the
dumping share (which the thrusters cancel apart); in ``attitude_control`` mode the
environment's torque alone (the wheels hold attitude). The stray force is the force the
thrusters deliver (D) less the position channels' command, over the steps of dumping periods:
dumping asks for a pure torque, and what arrives carries the valves' errors (their servo's dead
band, their lag, the thrust noise)."""


def new_wheel_metrics() -> np.ndarray:
    """A zeroed wheel-metrics record (an array of one :data:`WHEEL_METRICS` element)."""
    return np.zeros(1, dtype=WHEEL_METRICS)


class LoopState(NamedTuple):
    """Everything a run carries from one chunk to the next (arrays updated in place)."""

    flyer: np.ndarray  # (13,)
    valve: np.ndarray  # (M,) [m] true valve positions
    lag: np.ndarray  # (M,) [N] lagged net force
    eta: np.ndarray  # (2, M) Gauss-Markov states of nozzles A and B
    voltage: np.ndarray  # (M,) [V]
    f_cmd: np.ndarray  # (M,) [N] allocated thruster forces
    integ: np.ndarray  # (6,)
    deriv: np.ndarray  # (6,)
    y_prev: np.ndarray  # (6,) previous measured outputs
    wrench_cmd: np.ndarray  # (6,) force (C) and torque (D) commands
    thesis_x: np.ndarray  # (6, 2) T(s) filter states
    thesis_u: np.ndarray  # (6,) T(s) outputs (channel voltages)
    ref: np.ndarray  # (3, 3) reference position, velocity (at the period start), acceleration
    ref_next: np.ndarray  # (2, 3) reference position and velocity at the next period start
    target: np.ndarray  # (3,)
    move_dir: np.ndarray  # (3,) unit direction of the latest move, for the overshoot
    meas_buf: np.ndarray  # (latency + 1, 7) sampled measurements, newest at [0]
    meas: np.ndarray  # (7,) measurement the controller uses
    jet_prev: np.ndarray  # (7,) jet force and torque (C) at the previous step, and a valid flag
    work: np.ndarray  # (5, 6) controller scratch
    metrics: np.ndarray  # (1,) of :data:`METRICS`
    fault: np.ndarray  # (3,) int64 [code, step, first step outside the box or -1]
    wheel_speed: np.ndarray  # (W,) [rad/s] wheel speeds relative to the body
    wheel_motor: np.ndarray  # (W,) [N m] motor torques held over the control period
    wheel_mgmt: np.ndarray  # (N_MGMT_STATE,) momentum management state
    wheel_dump: np.ndarray  # (3,) [N m] management torque of the current period, D
    wheel_peak: np.ndarray  # (W,) [rad/s] peak |wheel speed|
    wheel_metrics: np.ndarray  # (1,) of :data:`WHEEL_METRICS`


class LoopRecords(NamedTuple):
    """Recorded samples at steps that are multiples of record_every."""

    position: np.ndarray  # (n, 3)
    velocity: np.ndarray  # (n, 3)
    quat_DC: np.ndarray  # (n, 4)
    omega_DC_D: np.ndarray  # (n, 3)
    reference: np.ndarray  # (n, 3)
    thrust: np.ndarray  # (n, M)
    valve: np.ndarray  # (n, M)
    voltage: np.ndarray  # (n, M)
    force_command: np.ndarray  # (n, 3) in C
    torque_command: np.ndarray  # (n, 3) in D
    src_force: np.ndarray  # (n, N_SOURCES, 3) [N] in C
    src_torque: np.ndarray  # (n, N_SOURCES, 3) [N m] in D
    wheel_speed: np.ndarray  # (n, W) [rad/s]
    wheel_torque: np.ndarray  # (n, W) [N m] motor torques
    wheel_momentum: np.ndarray  # (n, 3) [N m s] h in D
    dumping_torque: np.ndarray  # (n, 3) [N m] management torque in D


def allocate_loop_records(n: int, m: int, w: int = 0) -> LoopRecords:
    """NaN-filled records of n samples for m thrusters and w wheels."""
    nan = np.nan
    return LoopRecords(
        np.full((n, 3), nan),
        np.full((n, 3), nan),
        np.full((n, 4), nan),
        np.full((n, 3), nan),
        np.full((n, 3), nan),
        np.full((n, m), nan),
        np.full((n, m), nan),
        np.full((n, m), nan),
        np.full((n, 3), nan),
        np.full((n, 3), nan),
        np.full((n, N_SOURCES, 3), nan),
        np.full((n, N_SOURCES, 3), nan),
        np.full((n, w), nan),
        np.full((n, w), nan),
        np.full((n, 3), nan),
        np.full((n, 3), nan),
    )


@nb.njit(cache=True, error_model="numpy", inline="always")
def _nozzles(breaks, coef, lookup, travel, gain_a, gain_b, x):
    """Nozzle A's and B's forces [N] at valve position x (``gain_*`` include the density scale)."""
    fa = gain_a * ppoly_eval_lookup(breaks, coef, lookup, x)
    if gain_b == 0.0:  # nozzle B blanked
        return fa, 0.0
    return fa, gain_b * ppoly_eval_lookup(breaks, coef, lookup, travel - x)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _thruster_wrench(b, thrust):
    """Force and torque (D) of the thrusters: ``B thrust`` with B (6, M)."""
    f0 = f1 = f2 = t0 = t1 = t2 = 0.0
    for i in range(thrust.size):
        u = thrust[i]
        f0 += b[0, i] * u
        f1 += b[1, i] * u
        f2 += b[2, i] * u
        t0 += b[3, i] * u
        t1 += b[4, i] * u
        t2 += b[5, i] * u
    return (f0, f1, f2), (t0, t1, t2)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _attitude_error(q):
    """Small-angle vector of D relative to the reference C (identity), in D."""
    s = 2.0 if q[3] >= 0 else -2.0
    return (s * q[0], s * q[1], s * q[2])


# The helpers below take arrays and numbers, not the parameter tuples: numba reference-counts
# the arrays of a tuple passed to a function at every call, which in the step loop cost more
# than the arithmetic (about 600 atomic increments and decrements per step).
@nb.njit(cache=True, error_model="numpy", inline="always")
def _sample(buf, r, q, rng, pos_noise, att_noise):
    """Shift the latency buffer and store a new noisy sample of position and attitude."""
    for j in range(buf.shape[0] - 1, 0, -1):
        for n in range(7):
            buf[j, n] = buf[j - 1, n]
    if pos_noise > 0:
        r = (
            r[0] + pos_noise * rng.standard_normal(),
            r[1] + pos_noise * rng.standard_normal(),
            r[2] + pos_noise * rng.standard_normal(),
        )
    if att_noise > 0:
        dq = (
            0.5 * att_noise * rng.standard_normal(),
            0.5 * att_noise * rng.standard_normal(),
            0.5 * att_noise * rng.standard_normal(),
            1.0,
        )
        q = vec.qnormalize(vec.qmul(q, dq))
    for j in range(3):
        buf[0, j] = r[j]
    for j in range(4):
        buf[0, 3 + j] = q[j]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _advance_reference(
    k, wp_step, wp_target, shaped, target, move_dir, ref, ref_next, integ, accel_fraction,
    authority_F, mass, v_max, ts,
):  # fmt: skip
    """Waypoints that fall due at step k, and the reference over the coming period."""
    for w in range(wp_step.size):  # waypoint targets become active at their step
        if wp_step[w] == k:
            move = vec.sub(
                (wp_target[w, 0], wp_target[w, 1], wp_target[w, 2]),
                (target[0], target[1], target[2]),
            )
            length = vec.norm(move)
            for j in range(3):
                target[j] = wp_target[w, j]
                move_dir[j] = move[j] / length if length > 0 else 0.0
                if not shaped:
                    ref_next[0, j] = wp_target[w, j]
                    ref_next[1, j] = 0.0
    for j in range(3):  # the reference at this period's start
        ref[0, j] = ref_next[0, j]
        ref[1, j] = ref_next[1, j]
        ref[2, j] = 0.0
    if shaped:
        # the profile may use a share of each axis' authority beyond what the integrator holds
        # against the steady disturbance (the integrator is the disturbance estimate)
        for j in range(3):
            bias = integ[j]
            a_plus = accel_fraction * max(authority_F[j] - bias, 0.0) / mass
            a_minus = accel_fraction * max(authority_F[j] + bias, 0.0) / mass
            pos, vel, acc = reference_step(
                ref[0, j],
                ref[1, j],
                target[j],
                max(a_plus, 1e-9),
                max(a_minus, 1e-9),
                v_max,
                ts,
            )
            ref[2, j] = acc
            ref_next[0, j] = pos
            ref_next[1, j] = vel


@nb.njit(cache=True, error_model="numpy", inline="always")
def _pid_channels(meas, ref, shaped, mass, kp, ki, kd, tf, ts, deriv, y_prev, integ, u, e, cmd):
    """The six PID outputs u (force in C, torque in D) from the measurement; returns q_m."""
    r_m = (meas[0], meas[1], meas[2])
    q_m = (meas[3], meas[4], meas[5], meas[6])
    theta = _attitude_error(q_m)
    for j in range(6):
        if j < 3:
            e[j] = ref[0, j] - r_m[j]
            # derivative of the error: the shaped reference is smooth, so this does not kick,
            # and it damps the velocity error rather than the velocity (which would fight the
            # profile); a raw step differentiates the measurement only
            y = -e[j] if shaped else r_m[j]
            ff = mass * ref[2, j]
        else:
            e[j] = -theta[j - 3]
            y = theta[j - 3]
            ff = 0.0
        u[j], deriv[j] = pid_update(
            e[j], y, y_prev[j], integ[j], deriv[j], kp[j], ki[j], kd[j], tf[j], ts, ff
        )
        y_prev[j] = y
        cmd[j] = u[j]
    return q_m


@nb.njit(cache=True, error_model="numpy", inline="always")
def _allocate(
    allocator, b, pinv, lift, weights, lo, hi, q_m, wrench, f_cmd, achieved, u_sat, pinned, cols,
    gram,
):  # fmt: skip
    """Thruster forces for the wrench (D) and what they achieve (u_sat: force in C, torque in
    D, for the anti-windup); True if the allocation had to scale the wrench down."""
    if allocator == 0:
        scale_into(pinv, wrench, lo, hi, lift, f_cmd)
    elif allocator == 1:
        redistribute_into(b, pinv, wrench, lo, hi, weights, f_cmd, pinned, cols, gram)
    else:
        f = box_qp_kernel(b, wrench, lo, hi, weights, 1e-9)
        for i in range(f.size):
            f_cmd[i] = f[i]
    big = 0.0
    diff = 0.0
    for j in range(6):
        acc = 0.0
        for i in range(f_cmd.size):
            acc += b[j, i] * f_cmd[i]
        achieved[j] = acc
        big = max(big, abs(wrench[j]))
        diff = max(diff, abs(acc - wrench[j]))
    fa_C = vec.qrotate(q_m, (achieved[0], achieved[1], achieved[2]))
    for j in range(3):
        u_sat[j] = fa_C[j]
        u_sat[3 + j] = achieved[3 + j]
    return diff > 1e-9 * (big + 1e-30)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _thesis_filters(ta, tb, tc, td, x, wrench, out, u, u_sat):
    """Thesis drive: each channel's command through the discrete T(s) (state x (6, 2))."""
    for j in range(6):
        x0 = x[j, 0]
        x1 = x[j, 1]
        uj = wrench[j]
        out[j] = tc[0] * x0 + tc[1] * x1 + td * uj
        x[j, 0] = ta[0, 0] * x0 + ta[0, 1] * x1 + tb[0] * uj
        x[j, 1] = ta[1, 0] * x0 + ta[1, 1] * x1 + tb[1] * uj
        u_sat[j] = u[j]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _servo_voltages(
    f_cmd, valve, voltage, failed, neutral, single, calibration, size, scale, servo_gain, v_sat,
    inv_breaks, inv_coef, inv_lookup, inv1_breaks, inv1_coef, inv1_lookup, on,
):  # fmt: skip
    """Valve-servo voltage of every motor for the coming step."""
    for i in range(valve.size):
        if failed[i] or not on:
            target = neutral[i]
        else:
            f = f_cmd[i] / (scale * size[i])  # the nozzle's nominal curve
            if single[i]:
                target = ppoly_eval_lookup(inv1_breaks, inv1_coef, inv1_lookup, f)
            else:
                target = ppoly_eval_lookup(inv_breaks, inv_coef, inv_lookup, f)
        measured = valve[i] - calibration[i]  # the encoder misses the calibration error
        v = servo_gain * (target - measured)
        voltage[i] = min(max(v, -v_sat), v_sat)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _servo_voltages_plenum(
    f_cmd, valve, voltage, failed, neutral, calibration, servo_gain, v_sat, c_open, law, vp,
    travel, vb, vc, on,
):  # fmt: skip
    """Valve-servo voltages with the plenum model: each target is where the valve gives its
    allocated force at the present nozzle pressures (``c_open`` (2, M): nozzle A's and B's force
    fully open there), found from the valve's measured position; as the valves move the
    pressures follow, so the servo loop converges on the valves that give every force at once.
    A failed thruster's motor is dead (no voltage: its valve stays where it stuck)."""
    for i in range(valve.size):
        if failed[i]:
            voltage[i] = 0.0
            continue
        measured = valve[i] - calibration[i]  # the encoder misses the calibration error
        if on:
            target = valve_for_force(
                f_cmd[i], c_open[0, i], c_open[1, i], measured, law, vp, travel, vb, vc
            )
        else:
            target = neutral[i]
        v = servo_gain * (target - measured)
        voltage[i] = min(max(v, -v_sat), v_sat)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _plenum_bounds(c_open, failed, single, a0, a1, lo, hi):
    """The allocation's bounds with the plenum model, linearised about the present operating
    point: each thruster fully one way at the pressures its nozzles now see, the others where
    they are (``a0``, ``a1``: the valve law's open share at 0 and at the full travel); 0 for a
    failed thruster. Opening a nozzle lowers the pressure, so these promise a little more than
    the thruster gives alone; the next control period sees the pressures that follow."""
    for i in range(lo.size):
        if failed[i]:
            lo[i] = 0.0
            hi[i] = 0.0
            continue
        ca, cb = c_open[0, i], c_open[1, i]
        hi[i] = max(ca * a0 - cb * a1, 0.0)
        lo[i] = 0.0 if single[i] else min(ca * a1 - cb * a0, 0.0)


@nb.njit(cache=True, error_model="numpy")
def _plenum_nozzles(
    x, rho, law, vp, travel, vb, vc, full, single, fan, fan_breaks, fan_coef, mod, cl_module,
    cl_duct, nz_cluster, nz_cd, areas, mo, co, qn, tn, out, c_open,
):  # fmt: skip
    """Nozzle A's and B's forces ``out`` (2, M) [N] at valve positions x (M,) from the air
    system's operating point, and ``c_open`` (2, M) [N], each nozzle's force fully open at the
    pressures it now sees (for the servo); ``areas``, ``mo``, ``co``, ``qn``, ``tn`` are the
    operating point's work arrays (:func:`middeck.core.air_system.operating_point_arrays`)."""
    nozzle_areas_arrays(x, law, vp, travel, vb, vc, full, single, areas)
    operating_point_arrays(
        areas, rho, fan, fan_breaks, fan_coef, mod, cl_module, cl_duct, nz_cluster, nz_cd, mo, co,
        qn, tn,
    )  # fmt: skip
    gain = fan[FAN_THRUST_FACTOR] * 2.0 / fan[FAN_JET_CONTRACTION]
    for j in range(x.size):
        out[0, j] = tn[2 * j]
        out[1, j] = tn[2 * j + 1]
        for s in range(2):
            i = 2 * j + s
            c_open[s, j] = gain * nz_cd[i] * nz_cd[i] * full[i] * co[nz_cluster[i]]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _thesis_voltages(pinv, thesis_u, voltage, failed, v_sat, on):
    """Thesis drive: the T(s) outputs spread over the motors."""
    for i in range(voltage.size):
        acc = 0.0
        for j in range(6):
            acc -= pinv[i, j] * thesis_u[j]
        voltage[i] = 0.0 if (failed[i] or not on) else min(max(acc, -v_sat), v_sat)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _reference_now(ref, ratio, enabled, k, dt):
    """The reference position at step k, inside the current controller period."""
    tau = (k % ratio) * dt if enabled else 0.0
    return (
        ref[0, 0] + ref[1, 0] * tau + 0.5 * ref[2, 0] * tau * tau,
        ref[0, 1] + ref[1, 1] * tau + 0.5 * ref[2, 1] * tau * tau,
        ref[0, 2] + ref[1, 2] * tau + 0.5 * ref[2, 2] * tau * tau,
    )


@nb.njit(cache=True, error_model="numpy", inline="always")
def _accumulate(met, r, v, ref, target, move_dir, settle_band, sf, st_, thrust, k):
    """Running metrics over every step (exact whatever the recording interval); ``met`` is the
    :data:`METRICS` record, ``ref`` the reference position at step k."""
    met.peak_speed = max(met.peak_speed, vec.norm(v))
    err = vec.norm(vec.sub(r, ref))
    met.sum_sq_err += err * err
    met.max_err = max(met.max_err, err)
    met.count += 1.0
    off = vec.sub(r, (target[0], target[1], target[2]))
    if vec.norm(off) > settle_band:
        met.settle_step = k
    beyond = vec.dot(off, (move_dir[0], move_dir[1], move_dir[2]))
    met.overshoot = max(met.overshoot, beyond)
    for j in range(3):
        tot_f = 0.0
        tot_t = 0.0
        for s in range(N_SOURCES):
            tot_f += sf[s, j]
            tot_t += st_[s, j]
        met.peak_dist_force[j] = max(met.peak_dist_force[j], abs(tot_f))
        met.peak_dist_torque[j] = max(met.peak_dist_torque[j], abs(tot_t))
    for n_ in range(thrust.size):
        met.peak_thrust = max(met.peak_thrust, abs(thrust[n_]))


@nb.njit(cache=True, error_model="numpy", inline="always")
def _wheel_period(
    mode, axes, pinv, spin, torque_limit, speed_limit, form, gain, threshold, release, target,
    cap, off_periods, rows, table_step, table_torque, table_hold, dt, k, ts, tau_att, speed,
    mstate, motor, work, dump, wmet,
):  # fmt: skip
    """The wheels' control period at step k (:func:`~middeck.core.wheels.wheel_control_arrays`):
    new held motor torques, the management torque in ``dump`` and the dumping metrics; returns
    the thrusters' torque request and the attitude torque the wheels deliver."""
    thr, att, tau_m = wheel_control_arrays(
        mode, axes, pinv, spin, torque_limit, speed_limit, form, gain, threshold, release,
        target, cap, off_periods, rows, table_step, table_torque, table_hold, dt, k, ts,
        tau_att, speed, mstate, motor, work,
    )  # fmt: skip
    on = tau_m[0] != 0.0 or tau_m[1] != 0.0 or tau_m[2] != 0.0
    wmet.periods += 1.0
    if on:
        wmet.dump_periods += 1.0
        if wmet.dumping == 0.0:
            wmet.dump_events += 1.0
    wmet.dumping = 1.0 if on else 0.0
    for j in range(3):
        dump[j] = tau_m[j]
        wmet.peak_dump_torque[j] = max(wmet.peak_dump_torque[j], abs(tau_m[j]))
    return thr, att


@nb.njit(cache=True, error_model="numpy", inline="always")
def _dump_share(axes, pinv, tau_m):
    """``A A^+ tau_m``: the management torque the wheels take, which the thrusters add."""
    s0 = s1 = s2 = 0.0
    for i in range(axes.shape[0]):
        um = pinv[i, 0] * tau_m[0] + pinv[i, 1] * tau_m[1] + pinv[i, 2] * tau_m[2]
        s0 += um * axes[i, 0]
        s1 += um * axes[i, 1]
        s2 += um * axes[i, 2]
    return (s0, s1, s2)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _wheel_anti_windup(u_sat, att_wheels, axes, pinv, tau_m):
    """The attitude channels' achieved torque with wheels: the thrusters' achieved torque less
    the dumping share they were asked for, plus what the wheels delivered of the attitude
    torque (zero in ``experiment`` mode)."""
    share = _dump_share(axes, pinv, tau_m)
    for j in range(3):
        u_sat[3 + j] += att_wheels[j] - share[j]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _accumulate_wheels(wmet, peak, speed, axes, spin, pinv, mode, st_, tau_w, tau_m):
    """The wheels' running metrics at t_k (see :data:`WHEEL_METRICS`); ``st_`` holds the source
    torques and ``tau_w`` the wheels' torque on the body at t_k."""
    for i in range(speed.size):
        peak[i] = max(peak[i], abs(speed[i]))
    h = wheel_momentum_arrays(axes, spin, speed)
    share = _dump_share(axes, pinv, tau_m)
    for j in range(3):
        wmet.peak_momentum[j] = max(wmet.peak_momentum[j], abs(h[j]))
        tot = 0.0
        for s in range(N_SOURCES):
            tot += st_[s, j]
        if mode != MODE_ATTITUDE:
            tot += tau_w[j] + share[j]
        wmet.peak_hold_torque[j] = max(wmet.peak_hold_torque[j], abs(tot))
    return h


@nb.njit(cache=True, error_model="numpy", inline="always")
def _accumulate_stray(wmet, f_thr_D, wrench_D):
    """The stray force of a dumping step (see :data:`WHEEL_METRICS`)."""
    s = 0.0
    for j in range(3):
        d = f_thr_D[j] - wrench_D[j]
        wmet.peak_stray_force[j] = max(wmet.peak_stray_force[j], abs(d))
        s += d * d
    wmet.sum_sq_stray_force += s
    wmet.stray_steps += 1.0


@nb.njit(cache=True, error_model="numpy")
def closed_loop_kernel(
    st, k0, n_steps, dt, hs, p, a, c, rng, record_every, rec, record=True, final=True
):
    """Advance one run ``n_steps`` steps from global step k0 (see the module notes).

    ``hs`` holds the host at half-steps ``2 k0 .. 2 (k0 + n_steps)``; ``st`` is updated in place;
    with ``record``, samples at steps that are multiples of ``record_every`` go to ``rec`` at
    index ``k // record_every - ceil(k0 / record_every)``. A chunk that is not ``final`` stops
    before the step ``k0 + n_steps``, which the next chunk starts with, so that chunked and
    unchunked runs are identical. A non-finite state or a CM outside the cabin box stops the run
    with ``st.fault`` set. Reaction wheels come with ``c.wheels``; their state is in ``st``.
    """
    m = st.valve.size
    sf = np.empty((N_SOURCES, 3))
    st_ = np.empty((N_SOURCES, 3))
    scratch_f = np.empty((N_SOURCES, 3))
    scratch_t = np.empty((N_SOURCES, 3))
    thrust0 = np.zeros(m)
    thrust_m = np.zeros(m)
    thrust1 = np.zeros(m)
    noise = np.zeros(m)
    pinned = np.zeros(m, dtype=np.bool_)  # allocation scratch
    cols = np.zeros(m, dtype=np.int64)
    gram = np.zeros((max(m, 6) + 5, max(m, 6)))
    # the state and parameter arrays the loop uses, bound once (see the note above _sample)
    valve, lag, eta, voltage, f_cmd = st.valve, st.lag, st.eta, st.voltage, st.f_cmd
    meas, meas_buf, ref, ref_next = st.meas, st.meas_buf, st.ref, st.ref_next
    target, move_dir, integ, wrench_cmd = st.target, st.move_dir, st.integ, st.wrench_cmd
    u, e, wrench_D, u_sat, achieved = st.work[0], st.work[1], st.work[2], st.work[3], st.work[4]
    breaks, coef, lookup, travel = a.breaks, a.coef, a.lookup, a.travel
    gain_a = a.gain_a * a.scale
    gain_b = a.gain_b * a.scale
    wrench = a.wrench
    single, lw = a.single, a.lag_weights
    alloc_b = c.alloc_wrench
    cm_offset = (p.cm_offset_D[0], p.cm_offset_D[1], p.cm_offset_D[2])
    jet_origin, jet_axis, jet_flux, jet_core, jet_a = (
        p.jet_origin_C, p.jet_axis_C, p.jet_flux, p.jet_core, p.jet_a,
    )  # fmt: skip
    jet_table = p.jet_table
    lat_row = min(c.latency_steps // c.sensor_ratio, meas_buf.shape[0] - 1)
    valve0 = valve.copy()
    noz = np.empty((2, m))  # nozzle A and B forces at the current valve positions
    # the plenum model's arrays, bound once, and its scratch (docs/air_system.md, Integration)
    plenum = a.plenum
    ap = a.air
    air_fan, air_mod = pack_kernel_arrays(ap)
    air_law, air_vp, air_vb, air_vc = ap.valve_law, ap.valve_params, ap.valve_breaks, ap.valve_coef
    air_full, air_single, air_fb, air_fc = ap.nozzle_area, ap.single, ap.fan_breaks, ap.fan_coef
    air_clm, air_cld, air_nzc, air_cd = (
        ap.cluster_module, ap.cluster_duct_k, ap.nozzle_cluster, ap.nozzle_cd,
    )  # fmt: skip
    rho, air_travel = a.rho, ap.travel
    nz2 = 2 * m if plenum else 0
    air_areas, air_qn, air_tn = np.empty(nz2), np.empty(nz2), np.empty(nz2)
    air_mo = np.empty((air_mod.shape[0] if plenum else 0, 8))
    air_co = np.empty(air_cld.size if plenum else 0)
    c_open = np.zeros((2, m))  # each nozzle's force fully open at its present pressure
    noz_m = np.empty((2, m))  # at the step's middle and end
    noz_1 = np.empty((2, m))
    x_m = np.empty(m)
    x_1 = np.empty(m)
    lo_now = np.zeros(m)  # the allocation's bounds at the present operating point
    hi_now = np.zeros(m)
    air_a0 = open_fraction_value(0.0, air_law, air_vp, air_travel, air_vb, air_vc)
    air_a1 = open_fraction_value(air_travel, air_law, air_vp, air_travel, air_vb, air_vc)
    if plenum:
        _plenum_nozzles(
            valve, rho, air_law, air_vp, air_travel, air_vb, air_vc, air_full, air_single, air_fan,
            air_fb, air_fc, air_mod, air_clm, air_cld, air_nzc, air_cd, air_areas, air_mo, air_co,
            air_qn, air_tn, noz, c_open,
        )  # fmt: skip
    else:
        for n_ in range(m):
            noz[0, n_], noz[1, n_] = _nozzles(
                breaks, coef, lookup, travel, gain_a[n_], gain_b[n_], valve[n_]
            )
    first = (k0 + record_every - 1) // record_every
    x = st.flyer
    r = (x[0], x[1], x[2])
    v = (x[3], x[4], x[5])
    q = (x[6], x[7], x[8], x[9])
    w = (x[10], x[11], x[12])
    met = st.metrics[0]
    has_field = p.air_field.shell_D.shape[0] > 0  # the air field's checks only when it is on
    # reaction wheels (none: nw = 0 and every wheel branch is skipped)
    wp = c.wheels
    nw = wp.spin_inertia.size
    w_axes, w_pinv, w_spin, w_mode = wp.axes_D, wp.pinv_D, wp.spin_inertia, wp.mode
    w_tlim, w_slim, w_target, w_cap = wp.torque_limit, wp.speed_limit, wp.target_D, wp.torque_cap_D
    w_rows, w_tstep, w_ttorque = wp.profile_rows, wp.table_step, wp.table_torque
    wheel_speed, wheel_motor, wheel_mgmt = st.wheel_speed, st.wheel_motor, st.wheel_mgmt
    wheel_dump, wheel_peak = st.wheel_dump, st.wheel_peak
    wmet = st.wheel_metrics[0]
    w_prof = np.zeros(nw)
    wst = WheelStage(
        w_axes, w_spin, wp.viscous, wp.coulomb, wp.smoothing, wp.inv_inertia_s_D, wheel_motor,
        wheel_speed, np.zeros((4, nw)), False,
    )  # fmt: skip
    if record and nw > 0 and rec.wheel_speed.shape[1] < nw:
        raise ValueError("the records hold fewer wheels than the run has")
    w_att = (0.0, 0.0, 0.0)
    tau_w1 = (0.0, 0.0, 0.0)
    for i in range(n_steps + (1 if final else 0)):
        k = k0 + i
        j = 2 * i
        # 1. sensor
        if k % c.sensor_ratio == 0:
            _sample(meas_buf, r, q, rng, c.pos_noise, c.att_noise)
            for n_ in range(7):
                meas[n_] = meas_buf[lat_row, n_]
        # 2. controller: reference, six PID channels, allocation, anti-windup
        if c.enabled and k % c.ratio == 0:
            _advance_reference(
                k, c.wp_step, c.wp_target_C, c.shaped, target, move_dir, ref, ref_next, integ,
                c.accel_fraction, c.authority_force_D, p.mass, c.v_max, c.ts,
            )  # fmt: skip
            q_m = _pid_channels(
                meas, ref, c.shaped, p.mass, c.kp, c.ki, c.kd, c.tf, c.ts, st.deriv, st.y_prev,
                integ, u, e, wrench_cmd,
            )  # fmt: skip
            f_D = vec.qrotate_inv(q_m, (u[0], u[1], u[2]))
            for n_ in range(3):
                wrench_D[n_] = f_D[n_]
                wrench_D[3 + n_] = u[3 + n_]
            if nw > 0:  # the wheels' period: the thrusters get its torque request
                w_thr, w_att = _wheel_period(
                    w_mode, w_axes, w_pinv, w_spin, w_tlim, w_slim, wp.management, wp.gain,
                    wp.threshold, wp.release, w_target, w_cap, wp.off_periods, w_rows, w_tstep,
                    w_ttorque, wp.table_hold, wp.dt, k, c.ts, (u[3], u[4], u[5]), wheel_speed,
                    wheel_mgmt, wheel_motor, w_prof, wheel_dump, wmet,
                )  # fmt: skip
                for n_ in range(3):
                    wrench_D[3 + n_] = w_thr[n_]
            if c.drive == 0:
                f_lo, f_hi = a.f_min, a.f_max
                if plenum:  # each thruster's range at the pressures it now sees
                    _plenum_bounds(c_open, a.failed, air_single, air_a0, air_a1, lo_now, hi_now)
                    f_lo, f_hi = lo_now, hi_now
                if _allocate(
                    c.allocator, alloc_b, c.pinv, c.lift, c.alloc_weights, f_lo, f_hi,
                    q_m, wrench_D, f_cmd, achieved, u_sat, pinned, cols, gram,
                ):  # fmt: skip
                    met.saturated += 1.0
            else:
                _thesis_filters(
                    c.thesis_a, c.thesis_b, c.thesis_c, c.thesis_d, st.thesis_x, wrench_D,
                    st.thesis_u, u, u_sat,
                )  # fmt: skip
            if nw > 0 and c.drive == 0:
                _wheel_anti_windup(u_sat, w_att, w_axes, w_pinv, wheel_dump)
            for n_ in range(6):
                integ[n_] = pid_integrate(
                    integ[n_], e[n_], u[n_], u_sat[n_], c.ki[n_], c.tt[n_], c.ts
                )
        elif nw > 0 and k % c.ratio == 0:  # no controller: the wheels still follow the profile
            _wheel_period(
                w_mode, w_axes, w_pinv, w_spin, w_tlim, w_slim, wp.management, wp.gain,
                wp.threshold, wp.release, w_target, w_cap, wp.off_periods, w_rows, w_tstep,
                w_ttorque, wp.table_hold, wp.dt, k, c.ts, (0.0, 0.0, 0.0), wheel_speed,
                wheel_mgmt, wheel_motor, w_prof, wheel_dump, wmet,
            )  # fmt: skip
        # 3. voltages
        if a.enabled:
            if c.drive == 0 and plenum:
                _servo_voltages_plenum(
                    f_cmd, valve, voltage, a.failed, a.neutral, a.calibration, c.servo_gain,
                    a.v_sat, c_open, air_law, air_vp, air_travel, air_vb, air_vc, c.enabled,
                )  # fmt: skip
            elif c.drive == 0:
                _servo_voltages(
                    f_cmd, valve, voltage, a.failed, a.neutral, single, a.calibration, a.size,
                    a.scale, c.servo_gain, a.v_sat, a.inv_breaks, a.inv_coef, a.inv_lookup,
                    a.inv1_breaks, a.inv1_coef, a.inv1_lookup, c.enabled,
                )  # fmt: skip
            else:
                _thesis_voltages(c.pinv, st.thesis_u, voltage, a.failed, a.v_sat, c.enabled)
        # 4. actuators over the step: the nozzle forces at the valve's start are those at the
        # previous step's end; a valve that does not move needs no new evaluation
        if a.enabled and plenum:
            # every valve first, then the operating points at the middle and the end (a valve's
            # force depends on all of them), reused where nothing moved
            moved_m = False
            moved_1 = False
            for n_ in range(m):
                volt = voltage[n_]
                rate = 0.0 if abs(volt) < a.v_deadband else a.gear * a.k_m * volt
                x0 = valve[n_]
                x_m[n_] = valve_after(x0, rate, 0.5 * dt, travel)
                x_1[n_] = valve_after(x0, rate, dt, travel)
                moved_m = moved_m or x_m[n_] != x0
                moved_1 = moved_1 or x_1[n_] != x_m[n_]
            if moved_m:
                _plenum_nozzles(
                    x_m, rho, air_law, air_vp, air_travel, air_vb, air_vc, air_full, air_single,
                    air_fan, air_fb, air_fc, air_mod, air_clm, air_cld, air_nzc, air_cd, air_areas,
                    air_mo, air_co, air_qn, air_tn, noz_m, c_open,
                )  # fmt: skip
            else:
                noz_m[:, :] = noz
            if moved_1:
                _plenum_nozzles(
                    x_1, rho, air_law, air_vp, air_travel, air_vb, air_vc, air_full, air_single,
                    air_fan, air_fb, air_fc, air_mod, air_clm, air_cld, air_nzc, air_cd, air_areas,
                    air_mo, air_co, air_qn, air_tn, noz_1, c_open,
                )  # fmt: skip
            else:
                noz_1[:, :] = noz_m
        if a.enabled:
            for n_ in range(m):
                if plenum:
                    x0 = valve[n_]
                    valve0[n_] = x0
                    x1 = x_1[n_]
                    fa0, fb0 = noz[0, n_], noz[1, n_]
                    fam, fbm = noz_m[0, n_], noz_m[1, n_]
                    fa1, fb1 = noz_1[0, n_], noz_1[1, n_]
                else:
                    volt = voltage[n_]
                    rate = 0.0 if abs(volt) < a.v_deadband else a.gear * a.k_m * volt
                    x0 = valve[n_]
                    valve0[n_] = x0
                    fa0 = noz[0, n_]
                    fb0 = noz[1, n_]
                    xm = valve_after(x0, rate, 0.5 * dt, travel)
                    x1 = valve_after(x0, rate, dt, travel)
                    if xm == x0:
                        fam, fbm = fa0, fb0
                    else:
                        fam, fbm = _nozzles(
                            breaks, coef, lookup, travel, gain_a[n_], gain_b[n_], xm
                        )
                    if x1 == xm:
                        fa1, fb1 = fam, fbm
                    else:
                        fa1, fb1 = _nozzles(
                            breaks, coef, lookup, travel, gain_a[n_], gain_b[n_], x1
                        )
                noz[0, n_] = fa1
                noz[1, n_] = fb1
                u0 = fa0 - fb0
                um = fam - fbm
                u1 = fa1 - fb1
                f0 = lag[n_]
                fm = lw[4] * f0 + lw[5] * u0 + lw[6] * um + lw[7] * u1
                f1 = lw[0] * f0 + lw[1] * u0 + lw[2] * um + lw[3] * u1
                if a.noise_on:
                    # white jitter of nozzles A and B, jitter (N_A - N_B), drawn as one normal
                    jit = a.jitter * _SQRT2 * rng.standard_normal()
                    if fa0 + fb0 <= 0.0:
                        jit = 0.0  # a closed single nozzle has no flow to jitter
                    noise[n_] = a.noise_fraction * (fa0 * eta[0, n_] - fb0 * eta[1, n_]) + jit
                    eta[0, n_] = a.gm_phi * eta[0, n_] + a.gm_sigma * rng.standard_normal()
                    if not single[n_]:  # a blanked nozzle B has no flow to modulate
                        eta[1, n_] = a.gm_phi * eta[1, n_] + a.gm_sigma * rng.standard_normal()
                thrust0[n_] = f0 + noise[n_]
                thrust_m[n_] = fm + noise[n_]
                thrust1[n_] = f1 + noise[n_]
                valve[n_] = x1
                lag[n_] = f1
        f_t0, t_t0 = _thruster_wrench(wrench, thrust0)
        if nw > 0 and wmet.dumping != 0.0:
            _accumulate_stray(wmet, f_t0, wrench_D)
        fj1, tj1 = jets_at_arrays(
            r, q, cm_offset, jet_origin, jet_axis, jet_flux, jet_core, jet_a, p.radius,
            p.jet_model, p.jet_stepped, p.jet_fast, jet_table,
        )  # fmt: skip
        djf = (0.0, 0.0, 0.0)
        djt = (0.0, 0.0, 0.0)
        if p.jet_update == 1:  # second-order extrapolation from the previous step
            if st.jet_prev[6] > 0.5:
                djf = vec.sub(fj1, (st.jet_prev[0], st.jet_prev[1], st.jet_prev[2]))
                djt = vec.sub(tj1, (st.jet_prev[3], st.jet_prev[4], st.jet_prev[5]))
            for n_ in range(3):
                st.jet_prev[n_] = fj1[n_]
                st.jet_prev[3 + n_] = tj1[n_]
            st.jet_prev[6] = 1.0
        if nw > 0:
            dr1, dv1, dq1, dw1, tau_w1 = flyer_wheel_rhs(
                r, v, q, w, wheel_speed, j, hs, p, wst, f_t0, t_t0, fj1, tj1, sf, st_, k * dt,
                wst.work[0],
            )  # fmt: skip
        else:
            dr1, dv1, dq1, dw1 = flyer_rhs(
                r, v, q, w, j, hs, p, f_t0, t_t0, fj1, tj1, sf, st_, k * dt
            )
        # 5. record and accumulate metrics at t_k
        if record and k % record_every == 0:
            ir = k // record_every - first
            vec.store(rec.position[ir], r)
            vec.store(rec.velocity[ir], v)
            for n_ in range(4):
                rec.quat_DC[ir, n_] = q[n_]
            vec.store(rec.omega_DC_D[ir], w)
            ref_now = _reference_now(ref, c.ratio, c.enabled, k, dt)
            for n_ in range(3):
                rec.reference[ir, n_] = ref_now[n_]
                rec.force_command[ir, n_] = wrench_cmd[n_]
                rec.torque_command[ir, n_] = wrench_cmd[3 + n_]
            for n_ in range(m):
                rec.thrust[ir, n_] = thrust0[n_]
                rec.valve[ir, n_] = valve0[n_]
                rec.voltage[ir, n_] = voltage[n_]
            rec.src_force[ir] = sf
            rec.src_torque[ir] = st_
            if nw > 0:
                for n_ in range(nw):
                    rec.wheel_speed[ir, n_] = wheel_speed[n_]
                    rec.wheel_torque[ir, n_] = wheel_motor[n_]
                vec.store(
                    rec.wheel_momentum[ir], wheel_momentum_arrays(w_axes, w_spin, wheel_speed)
                )
                for n_ in range(3):
                    rec.dumping_torque[ir, n_] = wheel_dump[n_]
        ref_k = _reference_now(ref, c.ratio, c.enabled, k, dt)
        _accumulate(met, r, v, ref_k, target, move_dir, c.settle_band, sf, st_, thrust0, k)
        if nw > 0:
            _accumulate_wheels(
                wmet, wheel_peak, wheel_speed, w_axes, w_spin, w_pinv, w_mode, st_, tau_w1,
                wheel_dump,
            )  # fmt: skip
        if i == n_steps:
            break
        f_tm, t_tm = _thruster_wrench(wrench, thrust_m)
        f_t1, t_t1 = _thruster_wrench(wrench, thrust1)
        loads = StageLoads(
            thrust_force_mid=f_tm,
            thrust_torque_mid=t_tm,
            thrust_force_end=f_t1,
            thrust_torque_end=t_t1,
            jet_force=fj1,
            jet_torque=tj1,
            jet_force_step=djf,
            jet_torque_step=djt,
            extrapolate=p.jet_update == 1,
        )
        d1 = (dr1, dv1, dq1, dw1)
        if nw > 0:
            r, v, q, w = rk4_finish(
                r, v, q, w, d1, j, dt, hs, p, loads, scratch_f, scratch_t, k, wst
            )
        else:
            r, v, q, w = rk4_finish(r, v, q, w, d1, j, dt, hs, p, loads, scratch_f, scratch_t, k)
        _pack(x, r, v, q, w)
        met.last_step = k + 1
        if has_field and outside_field(x, p):
            met.outside_field_steps += 1.0
            if met.first_outside_field < 0:
                met.first_outside_field = k + 1
        if check_step(x, r, p.box_min_C, p.box_max_C, st.fault, k, True) or (
            has_field and stop_outside_field(x, p, st.fault, k)
        ):
            return
    _pack(x, r, v, q, w)
