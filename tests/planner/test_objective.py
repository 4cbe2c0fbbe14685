import numpy as np
import pytest

from hoap2_description.sensors import FOOT_SENSOR_NAMES
from planner.exceptions import SearchSpaceError, ShapeError
from planner.objective import (
    THESIS_GYRO_WEIGHTS,
    CenterOfPressureObjective,
    GyroObjective,
    HeadingChangeCost,
    LinearObjective,
    QuadraticObjective,
)


def test_gyro_objective_is_eq_4_6_with_the_yaw_rate_doubled():
    states = np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(GyroObjective()(states), [0.01 + 0.04 + 2 * 0.09, 2.0])
    assert THESIS_GYRO_WEIGHTS == (1.0, 1.0, 2.0)


def test_objectives_compose_and_describe_themselves():
    states = np.array([[0.1, 0.2, 0.3, 2.0]])
    combined = GyroObjective() + 0.5 * LinearObjective([3], [-1.0]) + QuadraticObjective(
        [3], [1.0], target=1.0)
    np.testing.assert_allclose(combined(states), 0.01 + 0.04 + 0.18 - 1.0 + 1.0)
    description = combined.describe()
    assert description["kind"] == "sum" and len(description["terms"]) == 3
    assert description["terms"][1] == {"kind": "scaled", "factor": 0.5, "term": {
        "kind": "LinearObjective", "columns": (3,), "weights": [-1.0]}}


def test_center_of_pressure_is_zero_when_centred_and_grows_off_centre():
    cop = CenterOfPressureObjective(columns=range(3, 11), min_load=0.0)
    gyro = np.zeros(3)
    even = np.concatenate([gyro, np.full(8, 20.0)])
    toes = even.copy()
    for i, name in enumerate(FOOT_SENSOR_NAMES):  # all load on the front sensors of each foot
        toes[3 + i] = 40.0 if "front" in name else 0.0
    swing = even.copy()
    swing[3:7] = 0.0  # left foot in the air, right foot centred
    values = cop(np.vstack([even, toes, swing]))
    np.testing.assert_allclose(values[[0, 2]], 0.0, atol=1e-15)
    np.testing.assert_allclose(values[1], 2 * 0.0415**2)


def test_objective_rejects_states_without_its_columns():
    with pytest.raises(ShapeError, match="reads columns"):
        GyroObjective()(np.zeros((4, 2)))
    with pytest.raises(ShapeError):
        QuadraticObjective([0, 1], [1.0])


def test_the_heading_change_is_the_mean_yaw_rate_times_the_cycle_duration():
    rows = np.arange(200)
    # two predicted cycles of 100 rows: a yaw rate oscillating about 0.02 rad/s, the x gyro
    # (column 0) large, which the heading change must not read
    states = np.column_stack([np.sin(rows), np.cos(rows),
                              0.02 + 0.3 * np.sin(2 * np.pi * rows / 100)])
    cost = HeadingChangeCost(50.0)
    assert cost.heading_change(states, 1.25) == pytest.approx(0.025, abs=1e-12)
    np.testing.assert_allclose(cost(np.array([0.025, -0.01, 0.005]), 0.005),
                               50.0 * np.array([0.02, -0.015, 0.0]) ** 2)
    assert cost.describe() == {"kind": "HeadingChangeCost", "weight": 50.0, "column": 2}
    with pytest.raises(ShapeError, match="column 2"):
        cost.heading_change(states[:, :2], 1.0)
    for bad in (-1.0, float("nan")):
        with pytest.raises(SearchSpaceError, match="heading weight"):
            HeadingChangeCost(bad)
