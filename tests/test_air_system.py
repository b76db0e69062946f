"""The fan-plenum-nozzle air system (issue 14): closed forms, invariants, references, kernels."""

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq, fsolve

import middeck
from middeck import params
from middeck.cli import main
from middeck.core import air_calibration as ac
from middeck.core import air_system as air
from middeck.scenario import ScenarioError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RHO = 1.2


@pytest.fixture(scope="module")
def dice():
    return middeck.load_scenario(EXAMPLES / "dice-air-system.toml")


@pytest.fixture(scope="module")
def iss():
    return middeck.load_scenario(EXAMPLES / "iss-air-system.toml")


@pytest.fixture(scope="module")
def calibration():
    return ac.fit_dice()


def _one_nozzle(fan, cd=0.8, area=2e-3, **kw):
    """A single-plenum system with one open nozzle (A of one T-thruster) and B shut."""
    return air.make_params(fan, nozzle_cd=[cd, cd], nozzle_area=[area, area], **kw)


def _kernel(areas, rho, p):
    nm, nc, nz = p.n_parallel.size, p.cluster_duct_k.size, p.nozzle_cd.size
    mod, pc, qn, tn = np.zeros((nm, 8)), np.zeros(nc), np.zeros(nz), np.zeros(nz)
    air.operating_point_kernel(np.asarray(areas, float), rho, p, mod, pc, qn, tn)
    return mod, pc, qn, tn


# --------------------------------------------------------------------------- closed forms
def test_one_orifice_on_a_linear_fan_curve_is_a_quadratic():
    # p_fan = p0 (1 - Q/Q0) meets p = R Q^2 with R = rho / (2 (Cd A)^2) + k:
    # R Q^2 + (p0/Q0) Q - p0 = 0.
    p0, q0, cd, area, k = 150.0, 0.05, 0.7, 1.5e-3, 2.0e3
    fan = air.FanCurve.table([0.0, q0], [p0, 0.0])
    p = _one_nozzle(fan, cd, area, internal_k=k)
    op = air.operating_point([area, 0.0], RHO, p)
    r = RHO / (2 * (cd * area) ** 2) + k
    q = (-p0 / q0 + math.sqrt((p0 / q0) ** 2 + 4 * r * p0)) / (2 * r)
    assert_allclose(op.flow, [q], rtol=1e-12)
    plenum = RHO * q * q / (2 * (cd * area) ** 2)
    assert_allclose(op.plenum_pressure, [plenum], rtol=1e-12)
    assert_allclose(op.fan_pressure, [p0 * (1 - q / q0)], rtol=1e-12)
    assert_allclose(op.nozzle_thrust, [2 * cd * cd * area * plenum, 0.0], rtol=1e-12, atol=0)
    # the kernel solves the same quadratic
    mod, _, _, tn = _kernel([area, 0.0], RHO, p)
    assert_allclose(mod[0, 0], q, rtol=1e-12)
    assert_allclose(tn[0], 2 * cd * cd * area * plenum, rtol=1e-12)


def test_two_identical_fans_in_parallel_double_the_flow_at_a_pressure():
    fan = air.FanCurve.astrobee()
    q = np.linspace(0.0, 0.07, 29)
    assert_allclose(
        air.fan_pressure(2 * q, fan, n_parallel=2), air.fan_pressure(q, fan), rtol=1e-14
    )
    assert_allclose(air.fan_pressure(q, fan, n_series=2), 2 * fan(q), rtol=1e-14)
    # and on a system: p0 (1 - (Q / (n Q0))^2) = R Q^2  ->  Q^2 = p0 / (p0 / (n Q0)^2 + R)
    p0, q0, cd, area = 40.0, 0.02, 0.8, 2e-3
    r = RHO / (2 * (cd * area) ** 2)
    for n in (1, 2, 3):
        p = _one_nozzle(air.FanCurve.backward_curved(p0, q0), cd, area, n_parallel=n)
        op = air.operating_point([area, 0.0], RHO, p)
        assert_allclose(op.flow, [math.sqrt(p0 / (p0 / (n * q0) ** 2 + r))], rtol=1e-12)


def test_fan_laws_at_a_fixed_flow_coefficient():
    # Q ~ N D^3 and dp ~ rho N^2 D^2: the curve maps onto itself.
    fan = air.FanCurve.astrobee()
    q = np.linspace(0.0, 0.08, 17)
    for n, d, s in ((0.5, 1.0, 1.0), (1.3, 0.7, 1.0), (1.0, 1.0, 1.2), (0.8, 0.69, 0.9)):
        got = air.fan_pressure(q * n * s**3, fan, n, d, s)
        assert_allclose(got, d * n * n * s * s * fan(q), rtol=1e-13)


def test_astrobee_form_is_its_published_cp_of_cq():
    # dp = rho w^2 D^2 Cp(CQ), CQ = Q / (w D^2 h), at each flight-software speed
    d, h = air.ASTROBEE_IMPELLER_DIAMETER_M, air.ASTROBEE_IMPELLER_HEIGHT_M
    cp = np.polynomial.Polynomial(air.ASTROBEE_CP_COEFFICIENTS)
    for rpm in air.ASTROBEE_SPEEDS_RPM:
        w = rpm * 2 * math.pi / 60
        fan = air.FanCurve.astrobee(rpm)
        cq = np.linspace(0, air.ASTROBEE_CQ_MAX, 41)
        assert_allclose(fan(cq * w * d * d * h), RHO * w * w * d * d * cp(cq), rtol=1e-12)


def test_star_network_against_a_direct_solve_of_the_node_equations():
    # Main plenum p0, two clusters behind ducts, a leak; solve the five node and branch
    # equations with fsolve (no conductance algebra) and compare.
    fan = air.FanCurve.backward_curved(200.0, 0.08)
    cd = np.array([0.8, 0.9, 0.7, 0.6])
    area = np.array([1e-3, 1.5e-3, 2e-3, 0.8e-3])
    duct = np.array([3e4, 1e5])
    p = air.make_params(
        fan,
        nozzle_cd=cd,
        nozzle_area=area,
        nozzle_cluster=[0, 0, 1, 1],
        cluster_module=[0, 0],
        cluster_duct_k=duct,
        internal_k=5e3,
        internal_linear=40.0,
        leak_area=4e-4,
    )
    op = air.operating_point(area, RHO, p)
    a1, a2 = cd[:2] @ area[:2], cd[2:] @ area[2:]

    def eqs(u):
        q, p0, p1, p2 = u
        q1, q2 = a1 * math.sqrt(2 * p1 / RHO), a2 * math.sqrt(2 * p2 / RHO)
        ql = 4e-4 * math.sqrt(2 * p0 / RHO)
        return [
            float(fan(q)) - 5e3 * q * q - 40.0 * q - p0,
            q - q1 - q2 - ql,
            p0 - p1 - duct[0] * q1 * q1,
            p0 - p2 - duct[1] * q2 * q2,
        ]

    sol = fsolve(eqs, [0.04, 50, 40, 30], xtol=1e-14)
    assert_allclose(op.flow, [sol[0]], rtol=1e-9)
    assert_allclose(op.plenum_pressure, [sol[1]], rtol=1e-9)
    assert_allclose(op.cluster_pressure, sol[2:], rtol=1e-9)


def test_motor_line_meets_a_quadratic_load_in_closed_form():
    # Every loss quadratic: the flow coefficient is speed-free, so the load is c w^2 and
    # tau_s (1 - w / w0) = c w^2 with c = P_ref / (eta w_ref^3) per fan.
    fan = air.FanCurve.backward_curved(80.0, 0.03)
    tau_s, n0_rpm, eta, w_ref = 0.02, 4000.0, 0.4, 3000 * air.RPM
    for fans in (1, 2):
        free = _one_nozzle(
            fan,
            0.8,
            2e-3,
            reference_speed_rpm=3000.0,
            n_parallel=fans,
            internal_k=1e4,
            fan_efficiency=eta,
        )
        ref = air.operating_point([2e-3, 0.0], RHO, free)
        c = float(ref.air_power[0]) / (eta * w_ref**3 * fans)
        w0 = n0_rpm * air.RPM
        w = (-tau_s / w0 + math.sqrt((tau_s / w0) ** 2 + 4 * c * tau_s)) / (2 * c)
        p = free._replace(
            motor_on=np.array([True]),
            motor_stall_torque=np.array([tau_s]),
            motor_no_load_speed=np.array([w0]),
        )
        op = air.operating_point([2e-3, 0.0], RHO, p)
        assert_allclose(op.speed, [w], rtol=1e-11)
        assert_allclose(_kernel([2e-3, 0.0], RHO, p)[0][0, 3], w, rtol=1e-11)


# --------------------------------------------------------------------------- invariants
def _random_areas(p, rng, n):
    return rng.uniform(0, 1, (n, p.nozzle_area.size)) * p.nozzle_area


def test_mass_conservation(dice, iss, rng):
    # nozzle flows plus the leak equal the fan flow, module by module
    for s in (dice, iss):
        p = params.air_system_params(s)
        areas = _random_areas(p, rng, 20)
        op = air.operating_point(areas, RHO, p)
        module_of = p.cluster_module[p.nozzle_cluster]
        for m in range(p.n_parallel.size):
            out = op.nozzle_flow[:, module_of == m].sum(-1) + op.leak_flow[:, m]
            assert_allclose(out, op.flow[:, m], rtol=1e-12)


def test_momentum_and_pressure_forms_of_the_thrust_agree(iss):
    p = params.air_system_params(iss)
    areas = p.nozzle_area * 0.6
    op = air.operating_point(areas, RHO, p)
    t = air.momentum_thrust(op.nozzle_flow, areas, RHO, p.jet_contraction, p.thrust_factor)
    assert_allclose(op.nozzle_thrust, t, rtol=1e-12)


def test_opening_a_nozzle_never_raises_another_nozzles_thrust(dice, iss, rng):
    # on the falling branch of the fan curve the pressure falls when any nozzle opens
    for s in (dice, iss):
        p = params.air_system_params(s)
        for _ in range(15):
            areas = _random_areas(p, rng, 1)[0]
            j = rng.integers(areas.size)
            more = areas.copy()
            more[j] = min(areas[j] + 0.3 * p.nozzle_area[j], p.nozzle_area[j])
            t0 = air.operating_point(areas, RHO, p).nozzle_thrust
            t1 = air.operating_point(more, RHO, p).nozzle_thrust
            others = np.arange(areas.size) != j
            assert np.all(t1[others] <= t0[others] * (1 + 1e-12))


def test_one_nozzle_opening_lowers_the_rest_on_a_cluster_network(rng):
    fan = air.FanCurve.backward_curved(150.0, 0.05)
    p = air.make_params(
        fan,
        nozzle_cd=np.full(6, 0.8),
        nozzle_area=np.full(6, 1e-3),
        nozzle_cluster=[0, 0, 1, 1, 2, 2],
        cluster_module=[0, 0, 0],
        cluster_duct_k=[1e4, 3e4, 0.0],
        internal_k=2e3,
        leak_area=1e-4,
    )
    base = np.full(6, 5e-4)
    t0 = air.operating_point(base, RHO, p).nozzle_thrust
    for j in range(6):
        more = base.copy()
        more[j] = 1e-3
        t1 = air.operating_point(more, RHO, p).nozzle_thrust
        assert np.all(np.delete(t1, j) < np.delete(t0, j))


def test_every_valve_closed_gives_zero_thrust_on_a_single_nozzle_flyer(iss):
    p = params.air_system_params(iss)
    x = np.full(12, p.travel)
    assert np.all(air.nozzle_areas(x, p) == 0.0)
    op = air.operating_point(air.nozzle_areas(x, p), RHO, p)
    assert np.all(op.nozzle_thrust == 0.0)
    assert np.all(op.leak_flow > 0.0)  # the blowers still push air through the leaks
    _, _, _, tn = _kernel(air.nozzle_areas(x, p), RHO, p)
    assert np.all(tn == 0.0)


def test_density_scaling_at_fixed_speed_equals_the_table_model(dice):
    # quadratic losses and a fixed fan speed: the flow is unchanged, thrust and pressure go as rho
    # (today's table scaling rho / rho_ref); a laminar loss breaks it.
    p = params.air_system_params(dice)
    p = p._replace(motor_on=np.zeros(1, bool))
    x = np.array([0.0, 0.01, 0.025, 0.03, 0.045, 0.05])
    ref = air.operating_point(air.nozzle_areas(x, p), RHO, p)
    for rho in (1.2 * 10.2 / 14.7, 0.9, 1.5):
        op = air.operating_point(air.nozzle_areas(x, p), rho, p)
        assert_allclose(op.flow, ref.flow, rtol=1e-12)
        assert_allclose(op.nozzle_thrust, ref.nozzle_thrust * rho / RHO, rtol=1e-12)
        assert_allclose(op.plenum_pressure, ref.plenum_pressure * rho / RHO, rtol=1e-12)
    lam = p._replace(internal_linear=np.array([300.0]))
    a = air.operating_point(air.nozzle_areas(x, lam), RHO, lam).flow
    b = air.operating_point(air.nozzle_areas(x, lam), 0.8, lam).flow
    assert abs(b[0] / a[0] - 1) > 1e-3


def test_motor_curve_gives_back_thrust_at_10_2_psi(dice):
    # the motor speeds up as the thinner air unloads it: thrust falls less than rho
    p = params.air_system_params(dice)
    x = np.array([0.0, 0.025, 0.025, 0.025, 0.025, 0.025])
    rho_eva = RHO * 10.2 / 14.7
    f_ref = air.thruster_forces(x, RHO, p)[0]
    f_eva = air.thruster_forces(x, rho_eva, p)[0]
    op = air.operating_point(air.nozzle_areas(x, p), [RHO, rho_eva], p)
    assert op.speed[1, 0] > op.speed[0, 0]
    assert rho_eva / RHO < f_eva / f_ref < 1.0


def test_filling_time_constant_matches_the_plenum_ode(dice, iss):
    # tau = C / (d(Q_out - Q_in)/dp0), here by central differences on the plenum pressure
    for s, vol in ((dice, 0.008), (iss, 0.002)):
        p = params.air_system_params(s)
        p = p._replace(motor_on=np.zeros(p.n_parallel.size, bool))
        areas = p.nozzle_area * 0.5
        op = air.operating_point(areas, RHO, p)
        one = air.OperatingPoint(*[np.atleast_1d(f)[..., :1] for f in op])
        tau = air.filling_time_constant(one, p, vol, 101325.0, RHO)
        curve = air.fan_curve_of(p)
        k, q_total, p0 = p.internal_k[0], float(op.flow[0]), float(op.plenum_pressure[0])
        s_cond = q_total / math.sqrt(p0)

        def q_in(pp, curve=curve, k=k, n=p.n_parallel[0]):  # fan flow against plenum pressure
            def gap(q):
                return float(air.fan_pressure(q, curve, n_parallel=n)) - k * q * q - pp

            return brentq(gap, 0.0, n * curve.q_free)

        h = 1e-4 * p0
        slope = s_cond * (math.sqrt(p0 + h) - math.sqrt(p0 - h)) - q_in(p0 + h) + q_in(p0 - h)
        assert_allclose(tau, vol / (1.4 * 101325.0) / (slope / (2 * h)), rtol=1e-6)
        assert tau < 1e-3  # [s] the plenum follows the valves at once


# --------------------------------------------------------------------------- valve laws
def test_valve_laws_open_and_close(dice, iss):
    for s in (dice, iss):
        p = params.air_system_params(s)
        x = np.linspace(0, p.travel, 301)
        a = air.open_fraction(x, p)
        assert a[0] == pytest.approx(1.0, abs=1e-15) and a[-1] == pytest.approx(0.0, abs=1e-15)
        assert np.all(np.diff(a) <= 0)
    # Astrobee's flap area: (h - L cos(theta_min + theta)) 2 w, within its rounding (5e-5)
    p = params.air_system_params(iss)
    f = air.ASTROBEE_FLAP
    theta = np.linspace(0, p.valve_params[3], 50)
    w = air.ASTROBEE_NOZZLE_WIDTHS_M[0]
    area = air.flap_open_area(
        theta, f["intake_height_m"], f["flap_length_m"], math.radians(f["min_angle_deg"]), w
    )
    frac = air.open_fraction(p.travel - theta / p.valve_params[3] * p.travel, p)
    assert_allclose(frac * p.nozzle_area[0], area, atol=5e-5 * p.nozzle_area[0])


def test_t_nozzle_open_area_is_not_constant(dice):
    # Table D.10: 1.9 g at either end, 2 x 0.6 g at neutral -- the wedge blocks more at neutral
    p = params.air_system_params(dice)
    ends = air.nozzle_areas(np.zeros(6), p)[:2].sum()
    neutral = air.nozzle_areas(np.full(6, 0.025), p)[:2].sum()
    assert neutral < 0.7 * ends


# --------------------------------------------------------------------------- references
def test_calibrated_dice_reproduces_table_d10_within_its_stated_error(calibration):
    c = calibration
    assert c.success
    # +-0.0005 N instrument and +-0.0007 N time variation (section 5.3.2), in scale grams
    assert c.max_g <= ac.reading_of(ac.STATED_ERROR_N)
    assert c.rms_g <= ac.READING_SIGMA_G
    assert abs(c.empty_mean_g - ac.EMPTY_MEAN_G) < 0.01  # [g] Table D.7 mean 1.258 g
    assert abs(c.full_mean_g / c.empty_mean_g - 0.70) < 0.01  # "a drop of approximately 30 %"
    # the full-on force of the table model, 9.31 mN, within the reading error (0.1 g = 0.49 mN)
    assert abs(c.model_g[0] * 4.9e-3 - 9.31e-3) < 0.49e-3
    # jets slower than the IPM's 10 m/s, as section 5.3 reports
    assert 1.0 < c.jet_speed_m_s < 10.0


def test_pinning_names_what_holds_each_unknown(calibration):
    pins = {k: [g for g, _ in v] for k, v in calibration.pins.items()}
    assert pins["cd"][0] == "estimate: Cd" and pins["leak_fraction"][0] == "estimate: leak"
    assert pins["internal_k_Pa_s2_m6"][0] == "30 % drop (full bus)"
    assert pins["fixed_open_fraction"][0] == "Table D.7 mean (empty bus)"
    assert pins["exponent"][0] == "Table D.10, 1.5-4.5 cm (fall, closing)"
    # an estimate's posterior is its prior: no measurement narrows it
    assert calibration.sigma["cd"] == pytest.approx(ac.PRIORS["cd"][1], rel=0.05)


def test_the_dice_example_holds_the_calibration(dice, calibration):
    want = ac.dice_section(calibration)
    a = dice.thrusters.air_system
    assert a.fan.pressure_scale_Pa == pytest.approx(want["fan"]["pressure_scale_Pa"], rel=1e-4)
    assert a.fan.flow_scale_m3_s == pytest.approx(want["fan"]["flow_scale_m3_s"], rel=1e-4)
    assert a.fan.motor.stall_torque_N_m == pytest.approx(
        want["fan"]["motor"]["stall_torque_N_m"], rel=1e-4
    )
    for key in ("exponent", "gap_ratio"):
        assert getattr(a.valve, key) == pytest.approx(want["valve"][key], rel=1e-4)
    m, w = a.modules[0], want["modules"][0]
    for key in ("leak_area_m2", "internal_k_Pa_s2_m6"):
        assert getattr(m, key) == pytest.approx(w[key], rel=1e-4)
    assert m.nozzle_cd[0] == pytest.approx(w["nozzle_cd"][0], rel=1e-4)
    assert m.open_area_m2[0] == pytest.approx(w["open_area_m2"][0], rel=1e-4)


def test_motor_line_passes_through_the_lab_point(calibration):
    v = calibration.values
    stall, no_load = ac.dice_motor(calibration)
    p = ac.bmu_params(v)._replace(
        motor_on=np.array([True]),
        motor_stall_torque=np.array([stall]),
        motor_no_load_speed=np.array([no_load * air.RPM]),
        fan_efficiency=ac.DICE_FAN_EFFICIENCY,
        fan_reference_speed=ac.DICE_SPEED_RPM * air.RPM,
        speed=np.array([ac.DICE_SPEED_RPM * air.RPM]),
    )
    op = air.operating_point(ac.bmu_areas(v, np.array([ac.BMU_NEUTRAL_M]), p), RHO, p)
    assert_allclose(op.speed, [[ac.DICE_SPEED_RPM * air.RPM]], rtol=1e-10)


def test_astrobee_plenum_pressure_against_its_own_aerodynamics(iss):
    # Astrobee's model: A = leak + sum Cd A_i; Cdp solves CQ = A sqrt(2 Cp(CQ)) / (D h);
    # dp = rho w^2 D^2 Cp; thrust 2 dp Cd^2 A_i 1.25. Written here from those equations.
    p = params.air_system_params(iss)
    d, h, w = air.ASTROBEE_IMPELLER_DIAMETER_M, air.ASTROBEE_IMPELLER_HEIGHT_M, 2800 * air.RPM
    cp = np.polynomial.Polynomial(air.ASTROBEE_CP_COEFFICIENTS)
    x = np.full(12, p.travel)
    x[[0, 3, 8, 10]] = [0.0, 0.004, 0.002, 0.007]
    areas = air.nozzle_areas(x, p)
    op = air.operating_point(areas, RHO, p)
    for m in range(2):
        sel = slice(12 * m, 12 * m + 12)
        a_eff = air.ASTROBEE_LEAK_AREA_M2[m] + p.nozzle_cd[sel] @ areas[sel]
        cq = brentq(lambda c, a=a_eff: c - a * np.sqrt(2 * cp(c)) / (d * h), 0, air.ASTROBEE_CQ_MAX)
        dp = RHO * w * w * d * d * cp(cq)
        assert_allclose(op.plenum_pressure[m], dp, rtol=1e-10)
        t = 2 * dp * p.nozzle_cd[sel] ** 2 * areas[sel] * 1.25
        assert_allclose(op.nozzle_thrust[sel], t, rtol=1e-10)


@pytest.mark.parametrize(
    "area_m2, cdp",
    # entries 60, 180, 240 and 330 of Astrobee's area -> Cdp table (gnc/pmc shared.cc, float32)
    [
        (0.000867862604, 0.0843423232),
        (0.00290896976, 0.0675634),
        (0.00459521171, 0.0481344871),
        (0.0164243504, 0.007123549),
    ],
)
def test_astrobee_area_table(area_m2, cdp):
    fan = air.FanCurve.astrobee(2500)
    w, d = 2500 * air.RPM, air.ASTROBEE_IMPELLER_DIAMETER_M
    p = air.make_params(
        fan, nozzle_cd=[1.0, 1.0], nozzle_area=[area_m2, 0.0], reference_speed_rpm=2500
    )
    op = air.operating_point([area_m2, 0.0], RHO, p)
    assert_allclose(op.plenum_pressure[0] / (RHO * w * w * d * d), cdp, rtol=2e-6)


def _axis_maxima(s):
    """Largest force along +-x, +-y, +-z: every nozzle pushing that way fully open, others shut."""
    p = params.air_system_params(s)
    dirs = np.array([u.direction_D for u in s.thrusters.units])
    out = {}
    for k, axis in enumerate("xyz"):
        for sign in (1, -1):
            x = np.where(dirs[:, k] * sign > 0.5, 0.0, p.travel)
            f = air.thruster_forces(x, RHO, p)
            out[f"{'+' if sign > 0 else '-'}{axis}"] = float(f @ (dirs[:, k] * sign))
    return out


def test_iss_axis_maxima_against_astrobees_published_values(iss):
    # Astrobee's published maxima ("A Brief Guide to Astrobee"): 0.849, 0.406, 0.486 N. With its
    # own blower, leaks and Cd the coupled model gives z within 3 % both ways and +y within 3 %;
    # -y is 19 % low (both y nozzles of PM1 share one blower, and PM1-4's Cd is 0.79).
    got = _axis_maxima(iss)
    assert got["+z"] == pytest.approx(0.486, rel=0.03)
    assert got["-z"] == pytest.approx(0.486, rel=0.03)
    assert got["+y"] == pytest.approx(0.406, rel=0.03)
    assert 0.75 * 0.406 < got["-y"] < got["+y"]


# Astrobee's propulsion model as nasa/astrobee states it (gnc/pmc/include/pmc/shared.h,
# gnc/pmc/src/shared.cc, pmc_sim.cc; gnc/matlab/physical_props/
# abp_astrobee_physical_properties_init.m; the table's construction in the Simulink blower model's
# bpm_blower_propulsion_module_prep.m), written out here in SI so that the oracle below shares no
# constant or function with middeck.
AB_INCH = 0.0254  # [m]
AB_RHO = 1.2  # [kg/m^3] gnc/pmc air_density (the Simulink parameters say 1.225)
AB_OMEGA = 2800.0 * 2.0 * math.pi / 60.0  # [rad/s] fastest of the flight speeds 2000/2500/2800 rpm
AB_D = 5.5 * AB_INCH  # [m] impeller outer diameter
AB_H = 1.6742 * AB_INCH  # [m] impeller trailing-edge height
AB_CP = (0.0825, 0.1278, -2.1758, 11.782, -45.013, 58.72)  # Cp(CQ), ascending powers [-]
AB_CQ_MAX = 0.33319  # [-] largest CQ of the impeller data
AB_CQ_STEP = 0.001  # [-] spacing of the CQ points the area -> Cdp table is built on
AB_LEAK = (0.0044667, 0.0042273)  # [m^2] "zero thrust area" of PM1, PM2 (Cd included)
AB_CD = (  # [-] discharge coefficients, nozzles 1-6 of PM1 and of PM2, "determined by test"
    (0.914971062, 0.755778254, 0.940762925, 0.792109779, 0.92401881, 0.930319765),
    (0.947114008, 0.764468916, 1.0, 0.90480943, 0.936555627, 0.893794766),
)
AB_WIDTH = tuple(w * AB_INCH for w in (5.0, 5.0, 2.8, 2.8, 2.8, 2.8))  # [m] nozzles 1-6
AB_INTAKE = 0.5154 * AB_INCH  # [m] nozzle intake height
AB_FLAP = 0.5353 * AB_INCH  # [m] flap length (two flaps per nozzle)
AB_OPEN = math.radians(79.91)  # [rad] theoretical fully open flap angle
AB_BLOWS = (  # unit vector each nozzle blows along; its thrust on the robot is the opposite
    ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1)),
    ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)),
)
AB_THRUST_FACTOR = 1.25  # [-] thrust_error_scale_factor


def _astrobee_pair_maxima():
    """[N] Astrobee's force along +-x, +-y, +-z with its pushing nozzles fully open, others shut.

    Per module: effective open area ``a = leak + sum Cd_i A_i`` [m^2]; Cdp from the area -> Cdp
    table (``a_k = CQ_k D h / sqrt(2 Cp(CQ_k))``, ``Cdp_k = Cp(CQ_k)`` at CQ_k = 0, 0.001, ...,
    linear in between, as pmc_sim's lookup); plenum pressure ``dp = rho w^2 D^2 Cdp`` [Pa];
    nozzle thrust ``2 dp Cd_i^2 A_i 1.25`` [N]. The open area of a nozzle is
    ``(h - L cos theta_open) 2 w`` [m^2].
    """
    cp = np.polynomial.Polynomial(AB_CP)
    cq = np.arange(0.0, AB_CQ_MAX, AB_CQ_STEP)
    table_area = cq * AB_D * AB_H / np.sqrt(2.0 * cp(cq))  # [m^2], increasing
    table_cdp = cp(cq)  # [-]
    # the table is Astrobee's: 334 entries, e.g. entries 100 and 300 of shared.cc (float32)
    assert table_area.size == 334
    assert_allclose(table_area[[100, 300]], [0.00147243857, 0.00865184888], rtol=1e-6)
    assert_allclose(table_cdp[[100, 300]], [0.081389904, 0.0212163], rtol=1e-6)
    a_open = (AB_INTAKE - AB_FLAP * math.cos(AB_OPEN)) * 2.0 * np.array(AB_WIDTH)  # [m^2]
    out = {}
    for k, axis in enumerate("xyz"):
        for sign, tag in ((1, "+"), (-1, "-")):
            force = 0.0
            for m in range(2):
                push = -np.array(AB_BLOWS[m], dtype=float)[:, k] * sign  # +1: pushes this way
                area = np.where(push > 0.5, a_open, 0.0)
                cd = np.array(AB_CD[m])
                cdp = np.interp(AB_LEAK[m] + cd @ area, table_area, table_cdp)
                dp = AB_RHO * AB_OMEGA**2 * AB_D**2 * cdp  # [Pa]
                force += (2.0 * dp * cd**2 * area * AB_THRUST_FACTOR) @ push
            out[tag + axis] = force
    return out


def test_iss_pair_maxima_against_astrobees_own_model(iss):
    # Astrobee's own propulsion model gives about +x 620.0, -x 602.3, +y 394.0, -y 329.1,
    # +z 479.9, -z 496.8 mN (the two nozzles per direction fully open, the others shut, at
    # 2800 rpm and 1.2 kg/m^3). middeck's coupled operating point must give each within 0.5 mN.
    want = _astrobee_pair_maxima()
    got = _axis_maxima(iss)
    assert_allclose(
        [want[k] for k in ("+x", "-x", "+y", "-y", "+z", "-z")],
        [620.0e-3, 602.3e-3, 394.0e-3, 329.1e-3, 479.9e-3, 496.8e-3],
        atol=0.05e-3,
    )
    for key, value in want.items():
        assert got[key] == pytest.approx(value, abs=0.5e-3), key
    # The published 0.849 N along x is not reached: it would take 85 Pa in both plenums, against
    # the 64.3 and 60.7 Pa at which the blowers meet the open x nozzles (docs/air_system.md).
    assert got["+x"] < 0.75 * 0.849


# --------------------------------------------------------------------------- kernel vs numpy
def _compare(p, areas, rho):
    op = air.operating_point(areas, rho, p)
    mod, pc, qn, tn = _kernel(areas, rho, p)
    ref = np.stack(
        [
            op.flow,
            op.fan_pressure,
            op.plenum_pressure,
            op.speed,
            op.air_power,
            op.shaft_power,
            op.electrical_power,
            op.leak_flow,
        ],
        axis=-1,
    )
    assert_allclose(mod, ref, rtol=1e-12, atol=0)
    assert_allclose(pc, op.cluster_pressure, rtol=1e-12, atol=0)
    assert_allclose(qn, op.nozzle_flow, rtol=1e-12, atol=0)
    assert_allclose(tn, op.nozzle_thrust, rtol=1e-12, atol=0)


def test_kernel_matches_numpy(dice, iss, rng):
    systems = [params.air_system_params(dice), params.air_system_params(iss)]
    p = systems[0]
    systems.append(p._replace(motor_on=np.zeros(1, bool), internal_linear=np.array([250.0])))
    systems.append(systems[1]._replace(motor_on=np.zeros(2, bool), speed=np.full(2, 200.0)))
    systems.append(
        air.make_params(
            air.FanCurve.table([0, 0.01, 0.02, 0.03, 0.04], [60, 62, 55, 35, 0]),
            nozzle_cd=np.full(6, 0.8),
            nozzle_area=np.full(6, 1e-3),
            nozzle_cluster=[0, 0, 1, 1, 2, 2],
            cluster_module=[0, 0, 1],
            cluster_duct_k=[1e4, 3e4, 0.0],
            internal_k=[2e3, 0.0],
            leak_area=[1e-4, 0.0],
            motor=[(0.01, 4000.0, False), (0.01, 3500.0, True)],
        )
    )
    for p in systems:
        for areas in _random_areas(p, rng, 12):
            _compare(p, areas, float(rng.uniform(0.8, 1.3)))
        _compare(p, np.zeros(p.nozzle_cd.size), RHO)  # everything shut


def test_unit_forces_kernel_matches_numpy(dice, iss, rng):
    for s in (dice, iss):
        p = params.air_system_params(s)
        m = p.single.size
        nm, nc = p.n_parallel.size, p.cluster_duct_k.size
        for _ in range(10):
            x = rng.uniform(-0.1, 1.1, m) * p.travel
            out = np.zeros(m)
            work = (
                np.zeros(2 * m),
                np.zeros((nm, 8)),
                np.zeros(nc),
                np.zeros(2 * m),
                np.zeros(2 * m),
            )
            air.unit_forces_kernel(x, RHO, p, *work, out)
            assert_allclose(out, air.thruster_forces(x, RHO, p), rtol=1e-12, atol=1e-15)
            fa = np.array([air.open_fraction_kernel(xi, p) for xi in x])
            assert_allclose(fa, air.open_fraction(x, p), rtol=1e-14, atol=1e-15)


def test_kernel_on_a_fan_with_a_stall_hump():
    # Astrobee's curve rises to a peak near CQ = 0.04: nearly closed systems sit left of it
    fan = air.FanCurve.astrobee()
    assert fan.q_peak > 0
    p = air.make_params(
        fan, nozzle_cd=[1.0, 1.0], nozzle_area=[1e-3, 0.0], reference_speed_rpm=2800
    )
    for a in (1e-6, 1e-5, 2e-4, 5e-4, 1e-3):
        _compare(p, np.array([a, 0.0]), RHO)


# --------------------------------------------------------------------------- shapes
@pytest.mark.parametrize("shape", [(), (7,), (3, 4)])
def test_batch_shapes(dice, shape):
    p = params.air_system_params(dice)
    x = np.broadcast_to(np.array([0.0, 0.01, 0.02, 0.03, 0.04, 0.05]), shape + (6,))
    areas = air.nozzle_areas(x, p)
    assert areas.shape == shape + (12,)
    rho = np.full(shape, RHO)
    op = air.operating_point(areas, rho, p)
    assert op.flow.shape == shape + (1,) and op.nozzle_thrust.shape == shape + (12,)
    assert op.cluster_pressure.shape == shape + (1,)
    assert air.thruster_forces(x, rho, p).shape == shape + (6,)
    q = np.full(shape, 0.01)
    assert air.fan_pressure(q, air.fan_curve_of(p), n_parallel=2).shape == shape
    assert air.orifice_flow(q, np.full(shape, 5.0), RHO).shape == shape
    assert air.nozzle_thrust(0.8, q, np.full(shape, 5.0)).shape == shape
    assert air.wedge_open_fraction(np.full(shape, 0.01), 0.05, 2.0, 1.0).shape == shape
    # every element equals its own solve
    flat = op.nozzle_thrust.reshape(-1, 12)
    one = air.operating_point(areas.reshape(-1, 12)[0], RHO, p).nozzle_thrust
    assert_allclose(flat[0], one, rtol=0, atol=0)


# --------------------------------------------------------------------------- scenario, builder
def test_builder_maps_imbalance_onto_discharge_coefficients(dice):
    s = dice.with_overrides({"thrusters.plenum_imbalance": True})
    p0, p1 = params.air_system_params(dice), params.air_system_params(s)
    r = np.asarray(s.thrusters.plenum_readings_g)
    assert_allclose(p1.nozzle_cd / p0.nozzle_cd, np.sqrt(r / r.mean()), rtol=1e-14)
    # at one pressure the thrusts stand as the readings, as the table model's gains
    t = air.nozzle_thrust(p1.nozzle_cd, p1.nozzle_area, 10.0)
    assert_allclose(t / t.mean(), r / r.mean(), rtol=1e-12)


def test_builder_single_nozzles_and_modules(iss):
    p = params.air_system_params(iss)
    assert p.nozzle_cd.size == 24 and np.all(p.nozzle_area[1::2] == 0)
    assert list(p.cluster_module) == [0, 1]
    assert list(p.nozzle_cluster[::2]) == [0] * 6 + [1] * 6
    assert_allclose(p.leak_area, air.ASTROBEE_LEAK_AREA_M2)
    assert p.travel == pytest.approx(iss.thrusters.force_curve.travel_m, rel=1e-4)


def test_air_system_sections_round_trip_through_toml(dice, iss):
    import tomllib

    from middeck.scenario.loader import validate

    for s in (dice, iss):
        assert validate(tomllib.loads(s.to_toml())) == s


def test_builder_needs_an_air_system():
    with pytest.raises(ScenarioError, match="thrusters.air_system"):
        params.air_system_params(middeck.preset("dice-shuttle-1997"))


@pytest.mark.parametrize(
    "override, key",
    [
        ({"thrusters.model": "plenum", "thrusters.air_system": None}, "thrusters.air_system"),
        (
            {"thrusters.air_system.modules[0].units": ["F1", "F9"]},
            "thrusters.air_system.modules[0].units",
        ),
        ({"thrusters.air_system.modules[0].units": ["F1", "F2"]}, "thrusters.air_system.modules"),
        (
            {"thrusters.air_system.modules[0].nozzle_cd": [0.8, 0.8]},
            "thrusters.air_system.modules[0].nozzle_cd",
        ),
        ({"thrusters.air_system.fan.coefficients": [1.0, 1.0]}, "thrusters.air_system.fan.curve"),
        (
            {"thrusters.air_system.fan.pressure_scale_Pa": -3.0},
            "thrusters.air_system.fan.pressure_scale_Pa",
        ),
        ({"thrusters.air_system.valve.travel_cm": 4.0}, "thrusters.air_system.valve"),
        ({"thrusters.air_system.valve.kind": "table"}, "thrusters.air_system.valve.open_fraction"),
        (
            {"thrusters.air_system.modules[0].clusters": [{"name": "c", "units": ["F1"]}]},
            "thrusters.air_system.modules[0].clusters",
        ),
    ],
)
def test_bad_air_system_is_one_keyed_error(dice, override, key):
    data = dice.to_dict()
    for path, value in override.items():
        node = data
        parts = path.replace("]", "").replace("[", ".").split(".")
        for part in parts[:-1]:
            node = node[int(part)] if part.isdigit() else node[part]
        if value is None:
            node.pop(parts[-1])
        else:
            node[parts[-1]] = value
    from middeck.scenario.loader import validate

    with pytest.raises(ScenarioError) as exc:
        validate(data)
    assert exc.value.key == key, str(exc.value)
    assert "\n" not in str(exc.value)


def test_check_command_accepts_the_plenum_switch(capsys):
    # phase B: the closed loop runs the plenum model (tests/test_air_system_loop.py)
    code = main(
        ["check", str(EXAMPLES / "dice-air-system.toml"), "--set", "thrusters.model=plenum"]
    )
    assert code == 0 and capsys.readouterr().err == ""


# --------------------------------------------------------------------------- CLI
def test_fit_air_system_command(tmp_path, capsys):
    out = tmp_path / "air.toml"
    assert main(["fit-air-system", "--toml", str(out)]) == 0
    text = capsys.readouterr().out
    assert "within" in text and "pinned by" in text
    import tomllib

    data = tomllib.loads(out.read_text())
    s = middeck.preset("dice-shuttle-1997").with_overrides(
        {"thrusters.air_system": data["thrusters"]["air_system"]}
    )
    assert s.thrusters.air_system.fan.count == 2
    # no overwrite without --force, and nothing written
    before = out.read_text()
    assert main(["fit-air-system", "--toml", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_text() == before
    assert main(["fit-air-system", "--toml", str(out), "--force"]) == 0  # its own output
    capsys.readouterr()
    # --force never replaces a file middeck did not write
    mine = tmp_path / "mine.toml"
    mine.write_text("# my own notes\n")
    assert main(["fit-air-system", "--toml", str(mine), "--force"]) == 2
    assert "not written by middeck" in capsys.readouterr().err
    assert mine.read_text() == "# my own notes\n"


def test_fit_air_system_bad_table(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("valve_position_cm,reading_g\n0,1\n1,nan\n")
    assert main(["fit-air-system", "--table", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1
