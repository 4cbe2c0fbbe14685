import numpy as np
import pytest

from eigenpose.exceptions import ConstantDataError, InsufficientDataError
from eigenpose.segmentation import (
    SegmentationParameters,
    concatenate,
    redundancy,
    save_segmentation,
    segment,
)
from hoap2_description.fileio import load_archive

TOLERANCE = 10  # frames: one step of n points


def _pattern(kind: int, cycles: int, period: int, rng) -> np.ndarray:
    """(cycles·period, 20) a closed curve in 20-D: pattern 0 or 1 (different shape, place,
    period)."""
    phase = 2 * np.pi * np.arange(cycles * period) / period
    basis = np.random.default_rng(10 + kind).normal(size=(4, 20))
    if kind == 0:
        z = np.column_stack([np.cos(phase), np.sin(phase), 0.3 * np.cos(2 * phase),
                             0.2 * np.sin(2 * phase)])
    else:
        z = np.column_stack([0.6 * np.cos(phase), 1.2 * np.sin(phase), 0.5 * np.sin(2 * phase),
                             0.3 * np.cos(3 * phase)])
    return z @ basis + (1.5 if kind else -1.5) + 0.05 * rng.normal(size=(len(phase), 20))


@pytest.fixture(scope="module")
def sequence():
    """Pattern A (4 cycles of 60), B (4 of 45), A again (4 of 60): joins at 240 and 420."""
    rng = np.random.default_rng(0)
    return concatenate([_pattern(0, 4, 60, rng), _pattern(1, 4, 45, rng),
                        _pattern(0, 4, 60, rng)])


@pytest.fixture(scope="module")
def result(sequence):
    return segment(sequence[0], SegmentationParameters())


def test_concatenate_reports_the_joins(sequence):
    data, joins = sequence
    assert data.shape == (660, 20) and joins == [240, 420]


def test_boundaries_found_within_tolerance(sequence, result):
    joins = sequence[1]
    assert len(result.boundaries) == len(joins)
    for found, known in zip(result.boundaries, joins, strict=True):
        assert abs(found - known) <= TOLERANCE


def test_repeated_pattern_merged_and_different_one_kept(result):
    first, middle, last = result.segments
    assert first.pattern == last.pattern != middle.pattern
    assert result.pattern_count == 2
    assert result.redundancy[0, 2] > result.threshold > result.redundancy[0, 1]


def test_redundancy_is_inverse_square_distance(result):
    network = result.networks[0]
    table = redundancy([network, network])
    curve = network.curve(100)
    distance = np.mean(np.linalg.norm(network.reconstruct(curve) - curve, axis=1))
    assert table[0, 1] == pytest.approx(1 / distance**2)
    assert table[1, 0] == 0


def test_save(tmp_path, result):
    arrays, metadata = load_archive(save_segmentation(result, tmp_path / "s.npz"), "Segmentation")
    assert arrays["segments"].tolist() == [[s.start, s.stop, s.pattern] for s in result.segments]
    assert metadata["parameters"]["alpha"] == 0.2


def test_bad_parameters_and_data():
    with pytest.raises(InsufficientDataError, match="alpha"):
        SegmentationParameters(alpha=1.5)
    with pytest.raises(InsufficientDataError, match="reduce"):
        SegmentationParameters(reduce="tsne")
    with pytest.raises(ConstantDataError):
        segment(np.ones((100, 20)))
    with pytest.raises(InsufficientDataError):
        segment(np.zeros((5, 20)))
    with pytest.raises(InsufficientDataError):
        concatenate([np.zeros((5, 3)), np.zeros((5, 4))])
