"""Relative motion of the free-flyer and its per-source split (MODEL.md section 10)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import cumulative_simpson, solve_ivp

import middeck
from middeck import params
from middeck.core import airjets as aj
from middeck.core import relative as rel
from middeck.core import sources as src
from middeck.core.cabin_drag import cabin_drag_force
from middeck.core.rotations import dcm_from_quat
from middeck.core.sources import N_SOURCES
from middeck.engine.flyer import flyer_rhs, jets_at
from middeck.engine.host import propagate_host

OFF = src.all_off()


def only(dice, *sources, **extra):
    ov = {**OFF, **{f"disturbances.{s}.enabled": True for s in sources}}
    ov.update({k.replace("__", "."): v for k, v in extra.items()})
    return dice.with_overrides(ov)


def test_cw_closed_form_satisfies_the_hill_equations():
    n = 1.1e-3
    s0 = np.array([0.3, -2.0, 0.5, 1e-3, 2e-3, -1e-3])
    t = np.linspace(0, 3000, 7)
    h = 1e-2
    x = rel.cw_propagate(t, s0, n)
    xp = rel.cw_propagate(t + h, s0, n)
    xm = rel.cw_propagate(t - h, s0, n)
    acc = (xp[:, 3:] - xm[:, 3:]) / (2 * h)
    assert_allclose(acc[:, 0], 2 * n * x[:, 4] + 3 * n**2 * x[:, 0], atol=1e-12)
    assert_allclose(acc[:, 1], -2 * n * x[:, 3], atol=1e-12)
    assert_allclose(acc[:, 2], -(n**2) * x[:, 2], atol=1e-12)


def test_orbital_offset_matches_clohessy_wiltshire(dice):
    # Closed form: with the host on its nominal LVLH attitude, the orbital-offset drift of the
    # free-flyer released at rest at home is the CW solution.
    s = only(
        dice,
        "orbital_offset",
        host__rotation="ideal_hold",
        survey__dt_s=1.0,
        survey__duration_s=1200.0,
    )
    ds = middeck.survey(s)
    cfg = params.host_config(s)
    p = params.flyer_params(s)
    dcm_HB = rel.DCM_HILL_O @ cfg.dcm_BO0.T
    state0 = np.concatenate([dcm_HB @ p.r_home_B, np.zeros(3)])
    hill = rel.cw_propagate(ds.time.values, state0, cfg.mean_motion)
    expected_B = hill[:, :3] @ dcm_HB  # (dcm_HB.T @ x) row-wise
    assert_allclose(ds.position.values, expected_B - p.r_home_B, rtol=0, atol=1e-9)  # [m]


def test_orbital_offset_reference_values(dice):
    # MODEL.md section 10: 2.4e-5 N for the 0.25 m radial offset (nose forward); 1.4e-3 N with the
    # 15 m radial offset of the nose-up attitude.
    fwd = middeck.survey(only(dice, "orbital_offset", survey__duration_s=1.0))
    assert abs(np.linalg.norm(fwd.force_orbital_offset.values[0]) - 2.4e-5) < 0.05e-5
    up = middeck.survey(
        only(
            dice,
            "orbital_offset",
            survey__duration_s=1.0,
            host__attitude__forward_surface=4,
            host__attitude__earth_surface=2,
        )
    )
    assert abs(np.linalg.norm(up.force_orbital_offset.values[0]) - 1.4e-3) < 0.05e-3
    assert np.linalg.norm(up.force_orbital_offset[0]) > np.linalg.norm(fwd.force_orbital_offset[0])


def test_apparent_force_split_sums_to_the_exact_equation(rng):
    # Invariant: the per-source apparent forces add up to m times the relative acceleration.
    shape = (4, 6)
    args = {
        k: rng.normal(size=shape + (3,)) * sc
        for k, sc in dict(
            R=10,
            Rd=1e-2,
            w=1e-3,
            wn=1e-3,
            ad=1e-5,
            asr=1e-8,
            ald=1e-6,
            als=1e-9,
            alg=1e-7,
            aly=1e-9,
        ).items()
    }
    z = rng.normal(size=shape + (3,))
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    n, m = 1.16e-3, 22.7
    parts = rel.apparent_forces_B(
        m,
        args["R"],
        args["Rd"],
        args["w"],
        args["wn"],
        z,
        n,
        args["ad"],
        args["asr"],
        args["ald"],
        args["als"],
        args["alg"],
        args["aly"],
    )
    omega_dot = args["ald"] + args["als"] + args["alg"] + args["aly"]
    exact = rel.relative_acceleration(
        args["R"], args["Rd"], args["w"], omega_dot, z, n, args["ad"] + args["asr"], 0.0, m
    )
    assert_allclose(sum(parts.values()), m * exact, rtol=1e-12, atol=1e-18)
    assert parts["drag"].shape == shape + (3,)


def test_flyer_kernel_matches_numpy_models(dice, rng):
    # The compiled right-hand side against the numpy reference models of every source, at 1e-12.
    s = dice.with_overrides(
        {
            "cabin.ventilation_C_m_s": [0.05, -0.02, 0.01],
            "freeflyer.cm_offset_D_m": [0.01, -0.02, 0.005],
            "disturbances.air_jets.accuracy": "exact",  # the ring quadrature, to 1e-12
        }
    )
    hs, _ = propagate_host(params.host_config(s), 20, 1.0)
    p = params.flyer_params(s)
    j = 17
    r = tuple(rng.normal(size=3) * 0.05)
    v = tuple(rng.normal(size=3) * 0.01)
    q = rng.normal(size=4)
    q = tuple(q / np.linalg.norm(q))
    w = tuple(rng.normal(size=3) * 0.01)
    sf, st = np.zeros((N_SOURCES, 3)), np.zeros((N_SOURCES, 3))
    zero = (0.0, 0.0, 0.0)
    fj, tj = jets_at(r, q, p)
    dr, dv, dq, dw = flyer_rhs(r, v, q, w, j, hs, p, zero, zero, fj, tj, sf, st, 0.5 * j)

    R = p.r_home_B + np.array(r)
    parts = rel.apparent_forces_B(
        p.mass,
        R,
        v,
        hs.omega_B[j],
        hs.omega_nominal_B[j],
        hs.nadir_B[j],
        hs.mean_motion,
        hs.a_drag[j],
        hs.a_srp[j],
        hs.alpha_drag[j],
        hs.alpha_srp[j],
        hs.alpha_gg[j],
        hs.alpha_gyro[j],
    )
    dcm_DC = dcm_from_quat(np.array(q))
    cm = np.array(r)
    center = cm - dcm_DC.T @ p.cm_offset_D
    jets = aj.Jets(p.jet_origin_C, p.jet_axis_C, p.jet_core / p.jet_a, np.full(len(p.jet_a), 2.0))
    f_jet, t_jet = aj.jet_wrench_C(center, cm, jets, p.air_density, p.radius, p.jet_a[0])
    f_cab = cabin_drag_force(v, p.v_air_C, p.air_density, 1.0, p.drag_cd_area)
    for name in ("drag", "srp", "gravity_gradient", "host_rotation", "orbital_offset"):
        assert_allclose(sf[src.INDEX[name]], parts[name], rtol=1e-12, atol=1e-20)
    assert_allclose(sf[src.INDEX["air_jets"]], f_jet, rtol=1e-11, atol=1e-18)
    assert_allclose(sf[src.INDEX["cabin_drag"]], f_cab, rtol=1e-13)
    assert_allclose(st[src.INDEX["air_jets"]], dcm_DC @ t_jet, rtol=1e-10, atol=1e-18)
    for name in ("flyer_gravity_gradient", "flyer_gyroscopic", "cabin_drag"):
        if not src.BY_NAME[name].has_force:
            assert np.all(sf[src.INDEX[name]] == 0.0)
        if not src.BY_NAME[name].has_torque:
            assert np.all(st[src.INDEX[name]] == 0.0)
    inertia = p.inertia_D
    torques = rel.apparent_torques_D(
        inertia,
        np.array(w),
        dcm_DC @ hs.omega_B[j],
        dcm_DC @ hs.omega_nominal_B[j],
        dcm_DC @ hs.alpha_drag[j],
        dcm_DC @ hs.alpha_srp[j],
        dcm_DC @ hs.alpha_gg[j],
        dcm_DC @ hs.alpha_gyro[j],
        dcm_DC @ hs.nadir_B[j],
        hs.mean_motion,
    )
    for name, expect in torques.items():
        assert_allclose(st[src.INDEX[name]], expect, rtol=1e-10, atol=1e-20)
    assert_allclose(st[0], -inertia @ dcm_DC @ hs.alpha_drag[j], rtol=1e-12)
    # total: the exact relative-motion equation with the real forces
    omega_dot = hs.alpha_drag[j] + hs.alpha_srp[j] + hs.alpha_gg[j] + hs.alpha_gyro[j]
    exact = rel.relative_acceleration(
        R,
        v,
        hs.omega_B[j],
        omega_dot,
        hs.nadir_B[j],
        hs.mean_motion,
        hs.a_drag[j] + hs.a_srp[j],
        f_jet + f_cab,
        p.mass,
    )
    assert_allclose(dv, exact, rtol=1e-11, atol=1e-18)
    # rotation: relative angular acceleration from the inertial Euler equation
    w_bi_D = dcm_DC @ hs.omega_B[j]
    w_di = np.array(w) + w_bi_D
    c_D = dcm_DC @ hs.nadir_B[j]
    t_real = dcm_DC @ t_jet + 3 * hs.mean_motion**2 * np.cross(c_D, inertia @ c_D)
    w_di_dot = np.linalg.solve(inertia, t_real - np.cross(w_di, inertia @ w_di))
    expect_dw = rel.relative_angular_acceleration_D(w_di, w_di_dot, w_bi_D, dcm_DC @ omega_dot)
    assert_allclose(dw, expect_dw, rtol=1e-10, atol=1e-16)


def test_survey_trajectory_matches_an_independent_integration(dice):
    # The engine's RK4 drift against scipy's DOP853 on the numpy equation (host attitude held).
    s = only(
        dice,
        "orbital_offset",
        "air_jets",
        "cabin_drag",
        host__rotation="ideal_hold",
        survey__dt_s=0.1,
        survey__duration_s=60.0,
    )
    ds = middeck.survey(s)
    cfg = params.host_config(s)
    p = params.flyer_params(s)
    n = cfg.mean_motion
    w = cfg.dcm_BO0 @ np.array([0.0, -n, 0.0])
    nadir = cfg.dcm_BO0 @ np.array([0.0, 0.0, 1.0])
    jets = aj.Jets(p.jet_origin_C, p.jet_axis_C, p.jet_core / p.jet_a, np.full(len(p.jet_a), 2.0))

    def rhs(_, x):
        r, v = x[:3], x[3:]
        f_jet, _ = aj.jet_wrench_C(r, r, jets, p.air_density, p.radius, p.jet_a[0])
        f = f_jet + cabin_drag_force(v, 0.0, p.air_density, 1.0, p.drag_cd_area)
        a = rel.relative_acceleration(
            p.r_home_B + r, v, w, np.zeros(3), nadir, n, np.zeros(3), f, p.mass
        )
        return np.concatenate([v, a])

    sol = solve_ivp(
        rhs, (0, 60), np.zeros(6), method="DOP853", rtol=1e-12, atol=1e-15, t_eval=ds.time.values
    )
    assert_allclose(ds.position.values, sol.y[:3].T, rtol=0, atol=1e-9)  # [m]
    assert np.abs(ds.position.values[-1, 0]) > 0.1  # it really moved


def test_integrating_the_split_reproduces_the_trajectory(dice):
    # Invariant: the recorded per-source forces, summed and integrated twice, give the recorded
    # drift (the split is exact, not an approximation).
    s = dice.with_overrides({"survey.dt_s": 0.05, "survey.duration_s": 40.0})
    ds = middeck.survey(s)
    t = ds.time.values
    acc = sum(ds[f"force_{k}"].values for k in src.FORCE_SOURCES) / s.freeflyer.mass_kg
    vel = cumulative_simpson(acc, x=t, axis=0, initial=0.0)
    pos = cumulative_simpson(vel, x=t, axis=0, initial=0.0)
    assert_allclose(vel, ds.velocity.values, rtol=0, atol=2e-8)  # [m/s]
    assert_allclose(pos, ds.position.values, rtol=0, atol=2e-7)  # [m]
    assert_allclose(ds.force_total.values, acc * s.freeflyer.mass_kg, rtol=1e-15)


def test_drift_converges_at_fourth_order(dice):
    # Invariant: halving the step divides the error by about 2^4 (RK4), for the full preset.
    # Over 64 s the jets spin DICE up to 1.6 rad/s, so the attitude sets the error.
    s = dice.with_overrides({"survey.duration_s": 64.0})
    finals = {}
    for dt in (0.5, 0.25, 0.125, 0.03125):
        ds = middeck.survey(s, dt_s=dt)
        finals[dt] = np.concatenate(
            [ds.position.values[-1], ds.attitude.values[-1], ds.angular_velocity.values[-1]]
        )
    e1 = np.linalg.norm(finals[0.5] - finals[0.03125])
    e2 = np.linalg.norm(finals[0.25] - finals[0.03125])
    e3 = np.linalg.norm(finals[0.125] - finals[0.03125])
    assert 12 < e1 / e2 < 20 and 12 < e2 / e3 < 20
    assert e3 < 1e-4


def test_survey_outputs_have_names_units_and_provenance(dice):
    ds = middeck.survey(dice, duration_s=10.0)
    for name in (*src.FORCE_SOURCES, "total"):
        assert ds[f"force_{name}"].dims == ("time", "axis")
        assert ds[f"force_{name}"].attrs["units"] == "N"
        assert ds[f"force_{name}"].attrs["frame"] == "C"
    for name in (*src.TORQUE_SOURCES, "total"):
        assert ds[f"torque_{name}"].attrs["frame"] == "D"
    for name in src.NAMES:  # a source that has no force (or torque) has no such variable
        assert (f"force_{name}" in ds) == src.BY_NAME[name].has_force
        assert (f"torque_{name}" in ds) == src.BY_NAME[name].has_torque
    for name in (
        "host_force_drag",
        "host_force_srp",
        "host_torque_gravity_gradient",
        "host_torque_drag",
        "host_torque_srp",
    ):
        assert ds[name].attrs["frame"] == "B"
    assert set(np.unique(ds.sunlit.values)) <= {0, 1}
    assert "[orbit]" in ds.attrs["scenario_toml"]
    assert middeck.load_scenario  # provenance parses back:
    import tomllib

    assert tomllib.loads(ds.attrs["scenario_toml"])["orbit"]["altitude_km"] == 200.0


@pytest.mark.parametrize("mode", ["lvlh_euler", "inertial"])
def test_other_attitude_modes_run(dice, mode):
    s = dice.with_overrides({"host.attitude.mode": mode, "host.attitude.euler321_deg": [0, 180, 0]})
    ds = middeck.survey(s, duration_s=20.0)
    assert np.isfinite(ds.force_total.values).all()
    # yaw 0, pitch 180, roll 0 is the nose-forward, PBD-up attitude: same start as lvlh (1, 4)
    base = middeck.survey(dice, duration_s=20.0)
    assert_allclose(ds.force_drag.values[0], base.force_drag.values[0], rtol=1e-9, atol=1e-15)
    if mode == "inertial":
        # in inertial hold the host turns relative to O: no nominal orbit rate
        assert_allclose(ds.host_omega.values[0], 0.0, atol=0)


def test_extra_jets_and_model_options_run_end_to_end(dice):
    s = dice.with_overrides(
        {
            "disturbances.air_jets.fans_on": [],
            "disturbances.air_jets.extra_jets": [
                {
                    "name": "vent",
                    "position_C_m": [0.0, 0.0, -0.8],
                    "direction_C": [0, 0, 1],
                    "diameter_m": 0.1,
                    "exit_speed_m_s": 1.0,
                }
            ],
            "disturbances.atmosphere.model": "nrlmsis",
            "disturbances.srp.model": "flat_plate",
            "disturbances.drag.corotating_atmosphere": True,
            "orbit.inclination_deg": 51.6,
        }
    )
    ds = middeck.survey(s, duration_s=30.0)
    f = ds.force_air_jets.values
    assert f[0, 2] > 0 and abs(f[0, 0]) < 1e-12  # the vent blows up, along +z
    assert 1e-11 < ds.density.values[0] < 1e-9
    assert np.isfinite(ds.force_total.values).all()


def test_heald_jets_are_weaker_than_momentum_jets(dice):
    # With the thesis's turbulent a = 3.3 the decayed-speed model under-predicts about 8-fold;
    # with a = 10 (laminar, set-parameters.msf) the jets barely decay and the models are closer.
    for a, ratio in ((3.3, 7.0), (10.0, 1.3)):
        s = dice.with_overrides({"disturbances.air_jets.turbulence_factor": a})
        m = middeck.survey(s, duration_s=2.0, dt_s=1.0)
        h = middeck.survey(s.with_overrides({"disturbances.air_jets.model": "heald1997"}), 2.0, 1.0)
        assert m.force_air_jets.values[0, 0] > ratio * h.force_air_jets.values[0, 0] > 0
