"""Drag of the cabin air on the free-flyer itself (MODEL.md section 11; standard, not thesis).

``F = -1/2 rho C_D A |v_rel| v_rel`` with ``v_rel = v_ff - v_air``, where v_ff is the free-flyer's
velocity relative to the cabin and v_air a uniform ventilation flow. Astrobee's simulator uses
C_D = 1.05 and A = 0.0929 m^2; for DICE the default is the jet disc area with C_D = 1.05
(assumption).

Assumptions and limitations
---------------------------
* Quadratic (high Reynolds number) drag with a constant coefficient; at 0.2 m/s and 0.3 m the
  Reynolds number is about 4e3, where a bluff body's C_D is roughly constant.
* The ventilation flow is uniform; jets are handled by the air-jet model only, so that nothing is
  counted twice. No aerodynamic torque.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def cabin_drag_kernel(v_rel_C, air_density, drag_cd_area):
    """The drag equation, the one home of it: ``-1/2 rho (C_D A) |v_rel| v_rel`` [N] in C.

    v_rel_C : (3,) tuple [m/s] the free-flyer's velocity relative to the air, in C.
    air_density : [kg/m^3]. drag_cd_area : [m^2] C_D times the reference area.

    Compiled (the free-flyer's right-hand side calls it) and callable from Python (the screening
    model calls it with the free-flyer at rest).
    """
    k = (
        -0.5
        * air_density
        * drag_cd_area
        * math.sqrt(v_rel_C[0] * v_rel_C[0] + v_rel_C[1] * v_rel_C[1] + v_rel_C[2] * v_rel_C[2])
    )
    return (k * v_rel_C[0], k * v_rel_C[1], k * v_rel_C[2])


def cabin_drag_force(v_ff_C, v_air_C, air_density, drag_cd, area_m2):
    """Quadratic drag on the free-flyer in C [N], for arrays (:func:`cabin_drag_kernel` per row).

    Parameters
    ----------
    v_ff_C : (..., 3) [m/s] free-flyer velocity relative to the cabin.
    v_air_C : (..., 3) [m/s] uniform air velocity relative to the cabin.
    air_density : (...) [kg/m^3]
    drag_cd : (...) drag coefficient.
    area_m2 : (...) [m^2] reference area.
    """
    v_ff, v_air = np.broadcast_arrays(
        np.asarray(v_ff_C, dtype=float), np.asarray(v_air_C, dtype=float)
    )
    shape = np.broadcast_shapes(
        v_ff.shape[:-1], np.shape(air_density), np.shape(drag_cd), np.shape(area_m2)
    )
    v_ff = np.broadcast_to(v_ff, (*shape, 3)).reshape(-1, 3)
    v_air = np.broadcast_to(v_air, (*shape, 3)).reshape(-1, 3)
    rho = np.broadcast_to(np.asarray(air_density, dtype=float), shape).reshape(-1)
    cd_area = np.broadcast_to(
        np.asarray(drag_cd, dtype=float) * np.asarray(area_m2, dtype=float), shape
    ).reshape(-1)
    out = np.empty((v_ff.shape[0], 3))
    for i in range(v_ff.shape[0]):
        v_rel = (v_ff[i, 0] - v_air[i, 0], v_ff[i, 1] - v_air[i, 1], v_ff[i, 2] - v_air[i, 2])
        out[i] = cabin_drag_kernel(v_rel, rho[i], cd_area[i])
    return out.reshape(*shape, 3)
