"""Heald (1997): the tables and the geometry that the DICE preset and the models take as given."""

from __future__ import annotations

import numpy as np

TABLE_D10_CM = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0)
"""Valve positions [cm] of Table D.10 (bus full)."""

TABLE_D10_G = (1.9, 1.8, 1.4, 0.9, 0.9, 0.6, 0.3, 0.2, 0.04, 0.0, 0.0)
"""Force readings [g] of Table D.10; the 2.5 cm cell is unreadable, 0.6 g is linear between."""

TABLE_D7_G = (0.9, 1.4, 1.1, 0.4, 2.0, 2.1, 0.9, 1.1, 1.8, 1.8, 0.6, 1.0)
"""Per-nozzle readings [g] of Table D.7 (empty bus), for the plenum-imbalance option."""

DIURNAL_TABLE_30DEG = (
    1.068,
    1.053,
    1.043,
    1.038,
    1.037,
    1.040,
    1.049,
    1.069,
    1.097,
    1.133,
    1.172,
    1.208,
    1.238,
    1.258,
    1.266,
    1.263,
    1.251,
    1.232,
    1.209,
    1.184,
    1.159,
    1.133,
    1.109,
    1.087,
)
"""Thesis Table 2.2: diurnal factor at 30 deg latitude, local solar hours 0 to 23."""

DICE_CLUSTERS_CM = ((9.5, 0.0, 0.0), (-6.6, 8.4, 0.0), (-6.6, -8.4, 0.0))
"""[cm] DICE's three thruster clusters in D (thesis section 5.4.2; MODEL.md section 14)."""

DICE_THRUSTERS = (
    ("F1", (9.5, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ("F2", (-6.6, 8.4, 0.0), (-0.7863183388224226, -0.6178215519319035, 0.0)),
    ("F3", (-6.6, -8.4, 0.0), (0.7863183388224226, -0.6178215519319035, 0.0)),
    ("F4", (9.5, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ("F5", (-6.6, 8.4, 0.0), (0.0, 0.0, 1.0)),
    ("F6", (-6.6, -8.4, 0.0), (0.0, 0.0, 1.0)),
)
"""(name, position_D [cm], unit direction_D) of DICE's six thrusters: F1-F3 at the clusters,
tangential (``z x p_hat``, an assumption), F4-F6 at the same clusters along +z
(:func:`middeck.core.allocation.thesis_geometry` computes the same from the clusters;
``tests/test_allocation.py`` checks that they agree)."""


G0_FORCE_BALANCE = 9.8
"""[m/s^2] the g the thesis's force balance readings were converted with."""


def reading_to_newton(reading_g, g=G0_FORCE_BALANCE, reflection=0.5):
    """Scale reading [g] to force [N]: ``reading * 1e-3 * g * reflection``."""
    return np.asarray(reading_g, dtype=float) * 1e-3 * g * reflection
