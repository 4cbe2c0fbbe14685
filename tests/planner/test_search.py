import numpy as np
import pytest

from planner.exceptions import SearchSpaceError
from planner.search import BruteForce, CrossEntropy, SearchBox, ZoomSearch


def bowl(centre):
    return lambda candidates: np.sum((candidates - centre) ** 2, axis=1)


@pytest.mark.parametrize("span", [0.0, 2 * np.pi, -1.0])
def test_box_rejects_phase_spans_outside_eq_4_12(span):
    with pytest.raises(SearchSpaceError, match="ε_φ"):
        SearchBox(1.0, span)


def test_box_maps_the_unit_cube_onto_eq_4_9_to_4_11():
    box = SearchBox(1.0, 0.2, (0.5, 0.1))
    points = box.from_unit(np.array([[1.0, 0.0, 1.0], [0.5, 0.5, 0.5]]))
    np.testing.assert_allclose(points, [[1.2, -0.5, 0.1], [1.1, 0.0, 0.0]])


@pytest.mark.parametrize("optimiser", [BruteForce(), ZoomSearch(), CrossEntropy()])
def test_every_optimiser_stays_in_the_box_with_phase_strictly_after_the_previous(optimiser):
    box = SearchBox(2.0, 0.1, (0.3, 0.3))
    seen = []

    def cost(candidates):
        seen.append(candidates)
        return bowl(np.array([1.0, 0.0, 0.0]))(candidates)  # optimum before the open end

    optimiser.minimise(cost, box, np.random.default_rng(0))
    seen = np.vstack(seen)
    assert np.all(seen[:, 0] > 2.0) and np.all(seen[:, 0] <= 2.1 + 1e-12)
    assert np.all(np.abs(seen[:, 1:]) <= 0.3 + 1e-12)


def test_fast_optimisers_reach_at_least_the_grid_optimum():
    rng = np.random.default_rng(0)
    for _ in range(20):
        centre = np.array([rng.uniform(1.0, 1.3), *rng.uniform(-0.4, 0.4, 2)])
        box = SearchBox(1.0, 0.3, (0.4, 0.4))
        grid = BruteForce(n_phase=32, n_offset=11).minimise(bowl(centre), box, rng)
        cem = CrossEntropy().minimise(bowl(centre), box, rng)
        assert cem.cost <= grid.cost + 1e-9
        assert cem.evaluations < grid.evaluations
        line = SearchBox(1.0, 0.3)
        grid_1d = BruteForce(n_phase=64).minimise(bowl(centre[:1]), line, rng)
        zoom = ZoomSearch().minimise(bowl(centre[:1]), line, rng)
        assert zoom.cost <= grid_1d.cost + 1e-12
        np.testing.assert_allclose(zoom.candidate, centre[:1], atol=1e-3)


def test_brute_force_is_a_uniform_grid():
    box = SearchBox(0.0, 1.0, (1.0,))
    result = BruteForce(n_phase=4, n_offset=3).minimise(bowl(np.array([0.5, 1.0])), box,
                                                        np.random.default_rng(0))
    assert result.evaluations == 12
    np.testing.assert_allclose(result.candidate, [0.5, 1.0])
