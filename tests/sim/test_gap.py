import json

import numpy as np
import pytest

from sim.exceptions import SimulationParameterError
from sim.gap import (
    COM_OFFSET_RADIUS,
    DELAY_PERIODS,
    FRICTION_SCALE_RANGE,
    MASS_SCALE_RANGE,
    SERVO_SCALE_RANGE,
    RobotGap,
    massive_links,
)
from sim.model import DEFAULT_GAINS, FRICTION, build_model


def within(values, bounds):
    low, high = bounds
    return bool(np.all((np.asarray(values) >= low) & (np.asarray(values) <= high)))


def test_the_same_seed_gives_the_same_robot_and_different_seeds_differ():
    assert RobotGap.from_seed(3) == RobotGap.from_seed(3)
    assert RobotGap.from_seed(3).to_dict() == RobotGap.from_seed(3).to_dict()
    gaps = [RobotGap.from_seed(seed) for seed in range(5)]
    assert len({gap.mass_scale for gap in gaps}) == 5
    assert len({gap.friction_scale for gap in gaps}) == 5


def test_every_perturbation_stays_in_its_range_over_50_seeds():
    gaps = [RobotGap.from_seed(seed) for seed in range(50)]
    masses = np.array([gap.mass_scale for gap in gaps])
    offsets = np.linalg.norm(np.array([gap.com_offset for gap in gaps]), axis=2)
    assert within(masses, MASS_SCALE_RANGE) and masses.std() > 0.04  # spread, not one value
    assert within(offsets, (0.0, COM_OFFSET_RADIUS)) and offsets.max() > 0.8 * COM_OFFSET_RADIUS
    for name in ("friction_scale",):
        assert within([getattr(gap, name) for gap in gaps], FRICTION_SCALE_RANGE)
    for name in ("stiffness_scale", "damping_scale"):
        assert within([getattr(gap, name) for gap in gaps], SERVO_SCALE_RANGE)
    assert {gap.delay_periods for gap in gaps} == set(DELAY_PERIODS)
    assert all(gap.links == massive_links() for gap in gaps)


def test_the_built_model_carries_the_drawn_masses_centres_of_mass_friction_and_gains():
    gap = RobotGap.from_seed(7)
    nominal, perturbed = build_model(), build_model(gap=gap)
    for name, scale, offset in zip(gap.links, gap.mass_scale, gap.com_offset, strict=True):
        assert perturbed.body(name).mass[0] == pytest.approx(nominal.body(name).mass[0] * scale)
        np.testing.assert_allclose(perturbed.body(name).ipos, nominal.body(name).ipos + offset,
                                   atol=1e-12)
    floor = perturbed.geom("floor").friction[0]
    assert floor == pytest.approx(FRICTION * gap.friction_scale)
    assert perturbed.actuator_gainprm[0, 0] == pytest.approx(DEFAULT_GAINS.kp * gap.stiffness_scale)
    assert perturbed.actuator_biasprm[0, 2] == pytest.approx(-DEFAULT_GAINS.kv * gap.damping_scale)


def test_the_nominal_gap_builds_the_model_itself():
    nominal, unperturbed = build_model(), build_model(gap=RobotGap.nominal())
    for field in ("body_mass", "body_ipos", "body_inertia", "geom_friction", "actuator_gainprm",
                  "actuator_biasprm"):
        np.testing.assert_array_equal(getattr(unperturbed, field), getattr(nominal, field))
    assert RobotGap.nominal().delay_periods == 0


def test_save_writes_the_perturbations_as_json(tmp_path):
    gap = RobotGap.from_seed(2)
    path = gap.save(tmp_path / "eval" / "robot_gap.json")
    saved = json.loads(path.read_text())
    assert saved["seed"] == 2 and saved["command_delay_periods"] == gap.delay_periods
    assert saved["links"]["torso"]["mass_scale"] == gap.mass_scale[gap.links.index("torso")]
    assert "ball" in saved["drawn_from"]["com_offset_m"]
    assert [p.name for p in path.parent.iterdir()] == ["robot_gap.json"]  # no temp file left


def test_bad_seeds_and_inconsistent_gaps_are_refused():
    with pytest.raises(SimulationParameterError, match="seed -1"):
        RobotGap.from_seed(-1)
    with pytest.raises(SimulationParameterError, match="one of each per link"):
        RobotGap(seed=None, links=("trunk",), mass_scale=(), com_offset=())
