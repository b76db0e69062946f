"""Benchmark B1: middeck's inertial host propagation against Basilisk, side by side.

Both sides propagate the same host-only problem: the Space Shuttle Orbiter of the
``dice-shuttle-1997`` preset on a circular 200 km orbit (R_E = 6378.1363 km, point-mass Earth with
mu = 3.986004418e14 m^3/s^2), nose forward with the payload bay away from Earth and turning at the
orbit rate, under gravity-gradient torque and exponential-atmosphere drag on its six flat
surfaces (no atmosphere rotation), RK4 at dt = 0.1 s for 5400 s (54000 steps).

* middeck: :func:`middeck.engine.inertial_host.propagate_inertial_host` (numba).
* Basilisk: ``spacecraft`` (hub only, RK4) with a point-mass gravity body,
  ``GravityGradientEffector``, ``exponentialAtmosphere`` and ``facetDragDynamicEffector`` (one
  facet per Orbiter surface, every facet located at the centre of pressure, so the drag torque
  is r_CP x F).

Basilisk semantics that middeck reproduces (read from the public Basilisk C++ sources, confirmed
by the agreement with the installed Basilisk):

* ``exponentialAtmosphere`` computes rho from the spacecraft state *message*, i.e. the state at
  the end of the previous task step, and ``facetDragDynamicEffector.UpdateState`` reads it once
  per task step; the density is then held over the four RK4 stages. Here the atmosphere and the
  drag module run before the spacecraft in the task (higher priority), so the step from t_n uses
  rho(r(t_n)).
* ``computeForceTorque`` of both effectors is called at every RK4 stage with the stage state
  (MRP attitude, inertial position and velocity); the drag direction is the inertial velocity
  rotated to B, the projected area of a facet is ``A max(0, n . v_hat)``, and the
  gravity-gradient torque uses the integrated position, ``3 mu / r^3 r_hat x (I r_hat)``.
* The effectors keep the values of the last evaluation, the fourth RK4 stage, which is what the
  message recorder and the variable logger read after the spacecraft's update at t_(n+1). The
  sample at t = 0 is the evaluation at the initial state (Basilisk's zero-length first step).

What is timed
-------------
* middeck: the whole :func:`propagate_inertial_host` call (array allocation, the compiled kernel,
  recording of the state and the loads at every step), after a warm-up call that compiles or
  loads the numba kernel.
* Basilisk: ``ExecuteSimulation()`` only; building the modules and ``InitializeSimulation()``
  are outside the timed region. The timed runs record the state and gravity-gradient messages
  with the C++ message recorders at every step. The drag force has no output message, so the
  drag history comes from a Python variable logger, used only in a separate validation run
  that does not enter the ratio (its cost is reported as ``basilisk_with_logger_us_per_step``).

Each side is run ``repeats`` times (at least 3) and the median wall-clock time is reported.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

SKIPPED = "Basilisk (pip package bsk) is not installed: pip install -e '.[peers]'"
MU = 3.986004418e14
"""[m^3/s^2] Earth gravitational parameter on both sides."""
DT = 0.1
"""[s] step."""
DURATION = 5400.0
"""[s] propagated time."""
ATMOSPHERE = (2.5e-10, 200e3, 40e3)
"""(rho0 [kg/m^3], h0 [m], H [m]): rho = rho0 exp(-(h - h0) / H), 2.5e-10 kg/m^3 at 200 km."""
TOLERANCE = 1e-9
"""Required max relative difference of the torque and drag histories."""


def _config():
    import middeck
    from middeck.params import host_config

    return host_config(middeck.preset("dice-shuttle-1997"))


def _basilisk_sim(config, steps, with_logger):
    """Build (not run) the Basilisk simulation; returns (sim, recorders)."""
    from Basilisk.simulation import (
        GravityGradientEffector,
        exponentialAtmosphere,
        facetDragDynamicEffector,
        spacecraft,
    )
    from Basilisk.utilities import (
        RigidBodyKinematics,
        SimulationBaseClass,
        macros,
        simIncludeGravBody,
    )

    from middeck.engine.inertial_host import initial_inertial_state

    x0 = initial_inertial_state(config, MU)
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("b1")
    proc.addTask(sim.CreateNewTask("dyn", macros.sec2nano(DT)))

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "orbiter"
    sc.hub.mHub = float(config.mass)
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    sc.hub.IHubPntBc_B = np.asarray(config.inertia_B, dtype=float).tolist()
    sc.hub.r_CN_NInit = [[x] for x in x0[0:3]]
    sc.hub.v_CN_NInit = [[x] for x in x0[3:6]]
    sigma_BN = RigidBodyKinematics.C2MRP(np.asarray(config.dcm_BO0, dtype=float))  # N = O(0)
    sc.hub.sigma_BNInit = [[float(x)] for x in sigma_BN]
    sc.hub.omega_BN_BInit = [[x] for x in x0[10:13]]

    grav = simIncludeGravBody.gravBodyFactory()
    earth = grav.createEarth()
    earth.isCentralBody = True
    earth.mu = MU
    grav.addBodiesTo(sc)

    rho0, h0, scale_height = ATMOSPHERE
    atmo = exponentialAtmosphere.ExponentialAtmosphere()
    atmo.ModelTag = "atmosphere"
    atmo.baseDensity = rho0 * math.exp(h0 / scale_height)
    atmo.scaleHeight = scale_height
    atmo.planetRadius = float(config.earth_radius)
    atmo.addSpacecraftToModel(sc.scStateOutMsg)

    drag = facetDragDynamicEffector.FacetDragDynamicEffector()
    drag.ModelTag = "facetDrag"
    r_cp = [float(x) for x in config.r_cp_B]
    for area, cd, normal in zip(config.areas, config.drag_cd, config.normals_B, strict=True):
        drag.addFacet(float(area), float(cd), [float(x) for x in normal], r_cp)
    drag.atmoDensInMsg.subscribeTo(atmo.envOutMsgs[0])
    sc.addDynamicEffector(drag)

    gg = GravityGradientEffector.GravityGradientEffector()
    gg.ModelTag = "gravityGradient"
    gg.addPlanetName(earth.planetName)
    sc.addDynamicEffector(gg)

    # priority order: atmosphere, drag (reads the density), spacecraft (integrates), gg (writes)
    sim.AddModelToTask("dyn", atmo, 100)
    sim.AddModelToTask("dyn", drag, 99)
    sim.AddModelToTask("dyn", sc, 98)
    sim.AddModelToTask("dyn", gg, 97)
    rec = {"state": sc.scStateOutMsg.recorder(), "gg": gg.gravityGradientOutMsg.recorder()}
    if with_logger:
        rec["atmo"] = atmo.envOutMsgs[0].recorder()
    for r in rec.values():
        sim.AddModelToTask("dyn", r, 10)
    if with_logger:
        rec["drag"] = drag.logger(["forceExternal_B", "torqueExternalPntB_B"])
        sim.AddModelToTask("dyn", rec["drag"], 9)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(steps * DT))
    # keep the Python wrappers alive as long as the simulation
    sim._b1_keep = (sc, grav, earth, atmo, drag, gg)
    return sim, rec


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _max_rel(a, b):
    """max_t |a_t - b_t| / max_t |b_t| with |.| the vector norm (b is the reference)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1:
        a, b = a[:, None], b[:, None]
    return float(np.max(np.linalg.norm(a - b, axis=-1)) / np.max(np.linalg.norm(b, axis=-1)))


def run(repeats: int = 3) -> dict:
    """Run benchmark B1, print a short table and return the figures.

    Parameters
    ----------
    repeats : timed runs per side (at least 3); the median is reported.

    Returns
    -------
    dict with ``middeck_us_per_step``, ``basilisk_us_per_step``, ``ratio`` (Basilisk / middeck),
    ``max_rel_diff_torque`` (gravity-gradient torque), ``max_rel_diff_drag`` (drag force),
    ``max_rel_diff_drag_torque``, ``max_rel_diff_density``, ``agree`` (both main differences
    below ``tolerance``), ``steps``, ``dt_s``, ``bsk_version`` and the raw run times; or
    ``{"skipped": ...}`` if Basilisk is not installed.
    """
    try:
        import Basilisk
    except ImportError:
        print(SKIPPED)
        return {"skipped": SKIPPED}
    from middeck.engine.inertial_host import propagate_inertial_host

    repeats = max(3, int(repeats))
    config = _config()
    steps = round(DURATION / DT)

    def middeck_run():
        return propagate_inertial_host(config, steps, DT, atmosphere=ATMOSPHERE, mu=MU)

    propagate_inertial_host(config, 10, DT, atmosphere=ATMOSPHERE, mu=MU)  # compile / load
    md_times = [_timed(middeck_run) for _ in range(repeats)]
    md = middeck_run()
    # what the density hold is worth: loads re-evaluated at each sample's state and density
    md_at_state = propagate_inertial_host(
        config, steps, DT, atmosphere=ATMOSPHERE, mu=MU, loads_at="state"
    )

    # validation run (also warms Basilisk up): with the drag logger
    sim, rec = _basilisk_sim(config, steps, with_logger=True)
    logged_time = _timed(sim.ExecuteSimulation)
    t_bsk = rec["state"].times() * 1e-9
    bsk_gg = rec["gg"].gravityGradientTorque_B
    bsk_drag = rec["drag"].forceExternal_B
    bsk_drag_torque = rec["drag"].torqueExternalPntB_B
    bsk_rho = rec["atmo"].neutralDensity
    bsk_r = rec["state"].r_BN_N
    del sim, rec

    bsk_times = []
    for _ in range(repeats):
        sim, rec = _basilisk_sim(config, steps, with_logger=False)
        bsk_times.append(_timed(sim.ExecuteSimulation))
        n_bsk = len(rec["state"].times())
        del sim, rec
    if n_bsk != steps + 1 or len(t_bsk) != steps + 1:
        raise RuntimeError(f"Basilisk recorded {n_bsk} samples, expected {steps + 1}")
    if np.max(np.abs(t_bsk - md.t_s)) > 1e-9:
        raise RuntimeError("the Basilisk and middeck time grids differ")

    # Basilisk's atmosphere message recorded at t_n was computed at t_n from the state message of
    # t_(n-1) and drove the step t_(n-1) -> t_n: the density of middeck's sample n.
    md_us = statistics.median(md_times) / steps * 1e6
    bsk_us = statistics.median(bsk_times) / steps * 1e6
    out = {
        "middeck_us_per_step": md_us,
        "basilisk_us_per_step": bsk_us,
        "ratio": bsk_us / md_us,
        "max_rel_diff_torque": _max_rel(md.torque_gg_B, bsk_gg),
        "max_rel_diff_drag": _max_rel(md.force_drag_B, bsk_drag),
        "max_rel_diff_drag_torque": _max_rel(md.torque_drag_B, bsk_drag_torque),
        "max_rel_diff_density": _max_rel(md.density, bsk_rho),
        "max_rel_diff_position": _max_rel(md.r_BN_N, bsk_r),
        "max_rel_diff_drag_loads_at_state": _max_rel(md_at_state.force_drag_B, bsk_drag),
        "max_rel_diff_torque_loads_at_state": _max_rel(md_at_state.torque_gg_B, bsk_gg),
        "tolerance": TOLERANCE,
        "steps": steps,
        "dt_s": DT,
        "repeats": repeats,
        "middeck_run_s": md_times,
        "basilisk_run_s": bsk_times,
        "basilisk_with_logger_us_per_step": logged_time / steps * 1e6,
        "bsk_version": getattr(Basilisk, "__version__", "unknown"),
        "timed": (
            "middeck: propagate_inertial_host() after a warm-up call (kernel compiled); "
            "Basilisk: ExecuteSimulation() only, after module set-up and InitializeSimulation(), "
            "with C++ recorders of the state and gravity-gradient messages; median of repeats"
        ),
    }
    out["agree"] = bool(
        out["max_rel_diff_torque"] < TOLERANCE and out["max_rel_diff_drag"] < TOLERANCE
    )
    _print(out)
    return out


def _print(out: dict) -> None:
    print(f"B1 against Basilisk {out['bsk_version']}: {out['steps']} RK4 steps of {out['dt_s']} s")
    print(f"  {'':28s}{'us/step':>12s}")
    print(f"  {'middeck (numba)':28s}{out['middeck_us_per_step']:12.3f}")
    print(f"  {'Basilisk':28s}{out['basilisk_us_per_step']:12.3f}")
    print(f"  {'Basilisk + Python logger':28s}{out['basilisk_with_logger_us_per_step']:12.3f}")
    print(f"  ratio Basilisk / middeck: {out['ratio']:.1f}")
    print(f"  max rel. diff. gravity-gradient torque: {out['max_rel_diff_torque']:.2e}")
    print(f"  max rel. diff. drag force:              {out['max_rel_diff_drag']:.2e}")
    print(f"  max rel. diff. drag torque:             {out['max_rel_diff_drag_torque']:.2e}")
    print(f"  max rel. diff. density:                 {out['max_rel_diff_density']:.2e}")
    print(
        "  (middeck with loads re-evaluated at the sample state: drag "
        f"{out['max_rel_diff_drag_loads_at_state']:.2e}, torque "
        f"{out['max_rel_diff_torque_loads_at_state']:.2e})"
    )
    verdict = "agree" if out["agree"] else "DO NOT agree"
    print(f"  histories {verdict} to {out['tolerance']:.0e}")


if __name__ == "__main__":
    run()
