"""The cabin's anchor: moving the home point keeps the cabin box, the jets and an air field
where they are in the host (issue 23; docs/design.md, "Where things are anchored")."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import middeck
from middeck import params
from middeck.core.constants import INCH
from middeck.engine.flyer import jets_at

HOME = (490.0, 0.0, 370.0)  # [in] DICE's home point in the Orbiter's structural frame


def test_an_anchor_at_home_changes_nothing(dice):
    a = params.flyer_params(dice)
    b = params.flyer_params(dice.with_overrides({"host.cabin_anchor_structural_in": list(HOME)}))
    for name in ("box_min_C", "box_max_C", "jet_origin_C", "r_home_B"):
        assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=0)


@pytest.mark.parametrize("shift_in", [(10.0, 0.0, 0.0), (-4.0, 6.0, 3.0)])
def test_moving_home_with_an_anchor_keeps_the_cabin_in_the_host(dice, shift_in):
    # The free-flyer held at the new home feels exactly what it felt at that point of the host
    # before: the jets are the same jets (closed form: their wrench at r = d from the old home
    # equals their wrench at r = 0 from the new one), and the box is the same box.
    d = np.asarray(shift_in) * INCH  # [m] new home relative to the old, in C (parallel to B)
    new = dice.with_overrides(
        {
            "host.home_structural_in": list(np.add(HOME, shift_in)),
            "host.cabin_anchor_structural_in": list(HOME),
        }
    )
    old_p, new_p = params.flyer_params(dice), params.flyer_params(new)
    assert_allclose(new_p.box_min_C, old_p.box_min_C - d, rtol=0, atol=1e-15)
    assert_allclose(new_p.box_max_C, old_p.box_max_C - d, rtol=0, atol=1e-15)
    assert_allclose(new_p.jet_origin_C, old_p.jet_origin_C - d, rtol=0, atol=1e-15)
    assert_allclose(new_p.r_home_B, old_p.r_home_B + d, rtol=0, atol=1e-12)
    q = (0.0, 0.0, 0.0, 1.0)
    f_old, t_old = jets_at(tuple(d), q, old_p)
    f_new, t_new = jets_at((0.0, 0.0, 0.0), q, new_p)
    assert_allclose(f_new, f_old, rtol=1e-12, atol=1e-18)  # [N]
    assert_allclose(t_new, t_old, rtol=1e-12, atol=1e-18)  # [N m]
    # without the anchor the cabin moves with home: the jets' wrench at home is unchanged
    moved = params.flyer_params(
        dice.with_overrides({"host.home_structural_in": list(np.add(HOME, shift_in))})
    )
    assert_allclose(moved.jet_origin_C, old_p.jet_origin_C, rtol=0, atol=0)


def test_a_home_outside_the_anchored_box_is_refused(dice):
    with pytest.raises(middeck.ScenarioError, match="must contain the home point"):
        dice.with_overrides(
            {
                "host.home_structural_in": [490.0 + 60.0, 0.0, 370.0],  # 1.5 m aft, past the box
                "host.cabin_anchor_structural_in": list(HOME),
            }
        )
