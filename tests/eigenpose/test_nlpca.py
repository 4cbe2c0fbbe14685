import numpy as np
import pytest

from eigenpose.exceptions import InsufficientDataError
from eigenpose.nlpca import CNLPCA, NLPCA


def _circle(points=120, noise=0.0, seed=0):
    theta = np.linspace(0, 2 * np.pi, points, endpoint=False)
    x = np.column_stack([np.cos(theta) + 1, 0.6 * np.sin(theta) + 2, 0.3 * np.cos(theta) + 3])
    return x + noise * np.random.default_rng(seed).normal(size=x.shape)


def _finite_difference_check(network, x):
    scaled = (x - network.offset) / network.scale
    _, grads = network._loss_and_gradient(network.weights, scaled)
    rng = np.random.default_rng(1)
    for k, weight in enumerate(network.weights):
        for _ in range(3):
            index = tuple(rng.integers(0, s) for s in weight.shape)
            step = 1e-6
            shifted = [w.copy() for w in network.weights]
            shifted[k][index] += step
            up = network._loss_and_gradient(tuple(shifted), scaled)[0]
            shifted[k][index] -= 2 * step
            down = network._loss_and_gradient(tuple(shifted), scaled)[0]
            assert grads[k][index] == pytest.approx((up - down) / (2 * step), rel=1e-4, abs=1e-9)


def test_gradients_match_finite_differences():
    x = _circle(noise=0.05)
    _finite_difference_check(NLPCA.fit(x, 2, 5, max_iter=5), x)
    _finite_difference_check(CNLPCA.fit(x, 4, max_iter=5), x)


def test_cnlpca_learns_a_closed_curve_and_its_angle():
    x = _circle(noise=0.01)
    network = CNLPCA.fit(x, hidden=3, seed=0)
    assert network.mse(x) < 1e-3
    theta = network.angle(x)
    steps = np.diff(np.unwrap(theta))
    assert np.all(steps * np.sign(steps.mean()) > 0)  # the angle runs round once, in order
    assert abs(np.unwrap(theta)[-1] - theta[0]) == pytest.approx(2 * np.pi * 119 / 120, rel=0.1)
    curve = network.curve(50)
    assert curve.shape == (50, 3)
    np.testing.assert_allclose(np.linalg.norm(network.encode(x), axis=1), 1.0)


def test_nlpca_reduces_and_reconstructs():
    rng = np.random.default_rng(2)
    t = rng.uniform(-1, 1, (300, 1))
    x = np.hstack([t, t**2, np.sin(2 * t), 0.5 * t**3]) + 0.01 * rng.normal(size=(300, 4))
    network = NLPCA.fit(x, components=1, hidden=8, seed=0)
    assert network.encode(x).shape == (300, 1)
    linear_error = np.mean(np.linalg.svd(x - x.mean(0), compute_uv=False)[1:] ** 2) / 4 / 300
    assert network.mse(x) < 0.2 * linear_error  # a curve, which one linear component misses


def test_same_seed_same_network_and_too_few_points():
    x = _circle()
    a, b = CNLPCA.fit(x, seed=3, max_iter=30), CNLPCA.fit(x, seed=3, max_iter=30)
    for wa, wb in zip(a.weights, b.weights, strict=True):
        np.testing.assert_array_equal(wa, wb)
    with pytest.raises(InsufficientDataError):
        CNLPCA.fit(x[:2])
