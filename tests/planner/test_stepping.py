"""The cost of a plan that lifts a sole too little to step, on sole loads made to order (the
physics predictor's tests check the loads it predicts against a recorded walk's)."""

import numpy as np
import pytest

from hoap2_description.walk import CONTACT_FRACTION
from planner.exceptions import SearchSpaceError, ShapeError
from planner.stepping import SteppingCost


def loads(length: int, cycles: int, lifted: tuple[int, int]) -> np.ndarray:
    """(cycles · length, 2) N: the left sole lifted for ``lifted[0]`` commands from each
    cycle's start, the right for ``lifted[1]`` from its middle, each carrying 100 N otherwise."""
    cycle = np.full((length, 2), 100.0)
    cycle[:lifted[0], 0] = 0.0
    cycle[length // 2:length // 2 + lifted[1], 1] = 0.0
    return np.tile(cycle, (cycles, 1))


def test_lifted_shares_are_each_soles_unloaded_share_of_each_cycle():
    cost = SteppingCost(1.0)
    forces = np.vstack([loads(100, 1, (20, 10)), loads(100, 1, (5, 0)), loads(100, 1, (0, 0))[:50]])
    np.testing.assert_allclose(cost.lifted_shares(forces, 100), [[0.2, 0.1], [0.05, 0.0]])
    # a sole still carrying a little of the weight is lifted, as the walk's contact rule says
    forces[:20, 0] = 0.5 * CONTACT_FRACTION * forces[:, 1].mean()
    assert cost.lifted_shares(forces, 100)[0, 0] == pytest.approx(0.2)
    with pytest.raises(ShapeError, match="no whole cycle"):
        cost.lifted_shares(forces[:99], 100)
    with pytest.raises(ShapeError, match=r"expected \(T, 2\)"):
        cost.lifted_shares(np.zeros((100, 8)), 100)


def test_the_shortfall_is_the_squared_lack_of_each_soles_lift_averaged_over_the_cycles():
    cost = SteppingCost(0.5)
    assert cost.shortfall(loads(100, 2, (20, 10)), 100) == 0.0
    assert cost.shortfall(loads(100, 2, (0, 0)), 100) == pytest.approx(2.0)
    # the right sole lifted 5 commands of 100: (1 − 0.05 / 0.1)² = 0.25 a cycle
    assert cost.shortfall(loads(100, 2, (20, 5)), 100) == pytest.approx(0.25)
    # one cycle of two short of it: half as much
    mixed = np.vstack([loads(100, 1, (20, 5)), loads(100, 1, (20, 20))])
    assert cost.shortfall(mixed, 100) == pytest.approx(0.125)
    diverged = loads(100, 1, (20, 20))
    diverged[3, 0] = np.nan
    assert np.isnan(cost.shortfall(diverged, 100))
    np.testing.assert_allclose(cost(np.array([0.0, 0.25, 2.0]), 3.0), [0.0, 0.375, 3.0])
    assert cost.describe() == {"kind": "SteppingCost", "weight": 0.5, "lift_share": 0.1}


def test_bad_settings_are_refused():
    with pytest.raises(SearchSpaceError, match="stepping weight"):
        SteppingCost(-0.1)
    with pytest.raises(SearchSpaceError, match="lift share"):
        SteppingCost(1.0, lift_share=1.5)
