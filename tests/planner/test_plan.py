import numpy as np
import pytest

from hoap2_description.trajectory import JointTrajectory
from planner.exceptions import InvalidPlanError
from planner.plan import Plan


def make_plan(**changes):
    n_steps = 6
    phase = np.linspace(0.5, 6.5, n_steps)
    fields = dict(
        coords=np.column_stack([np.mod(phase, 2 * np.pi), np.ones(n_steps), np.zeros(n_steps)]),
        phase=phase, joint_names=("right_knee", "left_knee"),
        q=np.column_stack([np.sin(phase), np.cos(phase)]) * 0.3, command_period=0.01,
        predicted_states=np.zeros((n_steps, 3)), predicted_cost=np.zeros(n_steps),
        out_of_range=np.zeros(n_steps, dtype=int), initial_states=np.zeros((2, 3)),
        initial_actions=np.zeros((1, 3)), metadata={"mode": "phase", "seed": 1})
    fields.update(changes)
    return Plan(**fields)


def test_save_load_round_trip(tmp_path):
    plan = make_plan()
    loaded = Plan.load(plan.save(tmp_path / "plan.npz"))
    for name in ("coords", "phase", "q", "predicted_states", "initial_actions"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(plan, name))
    assert loaded.joint_names == plan.joint_names and loaded.metadata == plan.metadata
    assert loaded.command_period == 0.01


def test_to_joint_trajectory_keeps_names_timing_and_provenance():
    plan = make_plan()
    trajectory = plan.to_joint_trajectory()
    assert isinstance(trajectory, JointTrajectory)
    assert trajectory.rate == pytest.approx(100.0)
    assert trajectory.joint_names == ("right_knee", "left_knee")
    np.testing.assert_array_equal(trajectory.q, plan.q)
    np.testing.assert_allclose(trajectory.time, plan.times)
    assert trajectory.metadata["mode"] == "phase"
    assert plan.duration == pytest.approx(0.06)


@pytest.mark.parametrize(("changes", "message"), [
    ({"phase": np.array([0.5, 0.4, 1, 2, 3, 4])}, "strictly increase"),
    ({"q": np.zeros((5, 2))}, "q has shape"),
    ({"joint_names": ("right_knee",)}, "joint names"),
    ({"command_period": 0.0}, "command_period"),
    ({"predicted_cost": np.full(6, np.nan)}, "not finite"),
])
def test_inconsistent_plans_are_rejected(changes, message):
    with pytest.raises(InvalidPlanError, match=message):
        make_plan(**changes)


def test_loading_a_damaged_plan_names_the_file(tmp_path):
    path = make_plan().save(tmp_path / "plan.npz")
    with np.load(path) as archive:
        arrays = dict(archive)
    arrays["phase"] = arrays["phase"][::-1]
    np.savez(path, **arrays)
    with pytest.raises(InvalidPlanError, match=r"plan\.npz"):
        Plan.load(path)
