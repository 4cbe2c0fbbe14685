"""What a cycle's commands travel with the support sole planted, and the cost of a plan that
travels less."""

import numpy as np
import pytest

from hoap2_description.joints import JOINT_NAMES
from hoap2_description.poses import home_pose
from planner.exceptions import SearchSpaceError, ShapeError
from planner.pipeline import load_motion, prepare_motion
from planner.reference_gait import GaitParameters
from planner.travel import MIN_COMMANDED_TRAVEL, TravelCost, commanded_travel, steady_travel


@pytest.fixture(scope="module")
def gait_cycle():
    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, description=description)
    return setup.cycle_q, setup.subspace.model.joint_names


def test_the_reference_gait_commands_the_two_steps_it_was_planned_with(gait_cycle):
    """The reference gait advances ``step_length`` a step, two steps a cycle: its commands
    travel that forward and nothing sideways; the same cycle run backwards travels as far
    back."""
    cycle, names = gait_cycle
    forward = commanded_travel(cycle, names)
    assert forward[0] == pytest.approx(2 * GaitParameters().step_length, rel=0.1)
    assert abs(forward[1]) < 0.05 * forward[0]
    np.testing.assert_allclose(commanded_travel(cycle[::-1], names), -forward, atol=1e-3)


def test_a_posture_held_travels_nowhere():
    q = np.tile(home_pose(), (20, 1))
    np.testing.assert_array_equal(commanded_travel(q, JOINT_NAMES), [0.0, 0.0])
    with pytest.raises(ShapeError, match="expected"):
        commanded_travel(q[:, :3], JOINT_NAMES)


def test_the_travel_cost_is_the_squared_shortfall_of_the_commanded_travel():
    cost = TravelCost(0.5, np.array([0.06, 0.0]))
    travels = np.array([[0.06, 0.0], [0.09, 0.01], [0.03, 0.0], [0.0, 0.05], [-0.03, 0.0]])
    np.testing.assert_allclose(cost.shortfall(travels), [0.0, 0.0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(cost(travels, 2.0), 0.5 * 2.0 * np.array([0, 0, 0.25, 1, 2.25]))
    assert cost.describe() == {"kind": "TravelCost", "weight": 0.5,
                               "commanded_m_per_cycle": [0.06, 0.0]}
    in_place = TravelCost(1.0, np.array([MIN_COMMANDED_TRAVEL / 2, 0.0]))
    np.testing.assert_array_equal(in_place(travels, 2.0), np.zeros(len(travels)))
    with pytest.raises(SearchSpaceError, match="travel weight"):
        TravelCost(-1.0, np.zeros(2))
    with pytest.raises(ShapeError, match="commanded travel"):
        TravelCost(1.0, np.zeros(3))


def test_the_steady_travel_is_the_last_cycles():
    """A rollout's travel per cycle is its last cycle's: a first cycle that carries the
    previous cycle's momentum does not count; a one-cycle rollout is its own."""
    first = np.outer(np.arange(1, 11), [0.004, 0.001])          # 0.04 m forward, 1 cm left
    second = first[-1] + np.outer(np.arange(1, 11), [0.002, 0.0])  # then 0.02 m forward
    path = np.vstack([first, second])
    np.testing.assert_allclose(steady_travel(path, 10), [0.02, 0.0])
    np.testing.assert_allclose(steady_travel(first, 10), [0.04, 0.01])
    with pytest.raises(ShapeError, match="trunk path"):
        steady_travel(path, 21)
    with pytest.raises(ShapeError, match="trunk path"):
        steady_travel(path[:, :1], 10)
