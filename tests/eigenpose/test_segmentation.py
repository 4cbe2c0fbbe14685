import numpy as np
import pytest

from eigenpose.exceptions import ConstantDataError, InsufficientDataError, ModelFileError
from eigenpose.nlpca import CNLPCA
from eigenpose.segmentation import (
    Segmentation,
    SegmentationParameters,
    _best_path,
    concatenate,
    redundancy,
    segment,
)
from hoap2_description.exceptions import FileFormatError
from hoap2_description.fileio import load_archive, save_archive

TOLERANCE = 5  # frames: half a step of n points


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


def synthetic_sequence() -> tuple[np.ndarray, list[int]]:
    """Pattern A (4 cycles of 60), B (4 of 45), A again (4 of 60): joins at 240 and 420.
    (Also run by bench/eigenpose_segmentation.py.)"""
    rng = np.random.default_rng(0)
    return concatenate([_pattern(0, 4, 60, rng), _pattern(1, 4, 45, rng),
                        _pattern(0, 4, 60, rng)])


@pytest.fixture(scope="module")
def sequence():
    return synthetic_sequence()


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
    # Table 2.1 alone: three segments, the first A and the last A redundant (Table 2.2).
    assert len(result.raw_segments) == 3
    assert result.redundancy[0, 2] > result.threshold > result.redundancy[0, 1]


def test_reallocation_moves_a_late_boundary_onto_the_change(sequence, result):
    # Table 2.1 can only end a segment n points at a time, and here it saw the change late.
    joins = sequence[1]
    assert abs(result.raw_segments[1].start - joins[0]) > TOLERANCE
    assert abs(result.boundaries[0] - joins[0]) <= TOLERANCE


def _distance(network, points):
    return np.mean(np.linalg.norm(network.reconstruct(points) - points, axis=1))


def test_redundancy_is_inverse_square_distance(result):
    network, other = result.networks
    curve = network.curve(100)
    table = redundancy([network, network])
    assert table[0, 1] == pytest.approx(1 / _distance(network, curve) ** 2)
    assert table[1, 0] == 0
    a, b = result.features[:240], result.features[240:420]
    nearest = min(_distance(other, a), _distance(network, b))
    assert redundancy([network, other], [a, b])[0, 1] == pytest.approx(1 / nearest**2)


def test_best_path_follows_the_cheaper_pattern_and_ignores_blips():
    rng = np.random.default_rng(0)
    errors = rng.uniform(0.0, 1.0, (2, 100))
    errors[0, 37:] += 3.0  # pattern 1 fits from frame 37 on
    errors[1, :37] += 3.0
    errors[1, 70] += 6.0  # a one-frame blip where pattern 0 fits better: two switches cost more
    labels, cost = _best_path(errors, penalty=10.0)
    assert labels.tolist() == [0] * 37 + [1] * 63
    assert cost == pytest.approx(errors[labels, np.arange(100)].sum() + 10.0)


def test_save_and_load_round_trip(tmp_path, result):
    path = result.save(tmp_path / "s.npz")
    arrays, metadata = load_archive(path, "Segmentation")
    assert arrays["segments"].tolist() == [[s.start, s.stop, s.pattern] for s in result.segments]
    assert metadata["parameters"]["alpha"] == 0.2
    loaded = Segmentation.load(path)
    np.testing.assert_array_equal(loaded.features, result.features)
    assert loaded.segments == result.segments and loaded.raw_segments == result.raw_segments
    assert loaded.boundaries == result.boundaries and loaded.pattern_count == 2
    np.testing.assert_array_equal(loaded.redundancy, result.redundancy)
    assert loaded.threshold == result.threshold and loaded.parameters == result.parameters
    for stored, network in zip(loaded.networks, result.networks, strict=True):
        assert isinstance(stored, CNLPCA)
        np.testing.assert_array_equal(stored.curve(50), network.curve(50))


def _rewrite(path, out, **changes):
    """A copy of the archive at ``path`` with arrays replaced (None: removed)."""
    with np.load(path) as archive:
        arrays = {name: archive[name] for name in archive.files}
    for name, value in changes.items():
        if value is None:
            del arrays[name]
        else:
            arrays[name] = value
    np.savez(out, **arrays)
    return out


def test_load_names_the_file_and_the_bad_field(tmp_path, result):
    path = result.save(tmp_path / "s.npz")
    other = save_archive(tmp_path / "other.npz", "EigenposeModel", {"mean": np.zeros(3)})
    with pytest.raises(FileFormatError, match="'__kind__' is 'EigenposeModel', expected 'Seg"):
        Segmentation.load(other)
    missing = _rewrite(path, tmp_path / "missing.npz", redundancy=None)
    with pytest.raises(FileFormatError, match=r"missing\.npz: missing field 'redundancy'"):
        Segmentation.load(missing)
    network = _rewrite(path, tmp_path / "network.npz", network_1_weight_3=None)
    with pytest.raises(FileFormatError, match="missing field 'network_1_weight_3'"):
        Segmentation.load(network)
    bad = _rewrite(path, tmp_path / "bad.npz", segments=np.array([[0, 700, 0]]))
    with pytest.raises(ModelFileError, match=r"bad\.npz: field 'segments' has the row"):
        Segmentation.load(bad)
    nodes = _rewrite(path, tmp_path / "nodes.npz", network_0_weight_2=np.zeros((5, 3)))
    with pytest.raises(ModelFileError, match="'network_0_weight_2' has 3 feature nodes"):
        Segmentation.load(nodes)
    shape = _rewrite(path, tmp_path / "shape.npz", network_0_offset=np.zeros(4))
    with pytest.raises(ModelFileError, match="field 'network_0_offset' has shape"):
        Segmentation.load(shape)


def test_bad_parameters_and_data():
    with pytest.raises(InsufficientDataError, match="alpha"):
        SegmentationParameters(alpha=1.5)
    with pytest.raises(InsufficientDataError, match="reduce"):
        SegmentationParameters(reduce="tsne")
    with pytest.raises(InsufficientDataError, match="merge_metric"):
        SegmentationParameters(merge_metric="hausdorff")
    with pytest.raises(InsufficientDataError, match="switch_frames"):
        SegmentationParameters(switch_frames=-1)
    with pytest.raises(ConstantDataError):
        segment(np.ones((100, 20)))
    with pytest.raises(InsufficientDataError):
        segment(np.zeros((5, 20)))
    with pytest.raises(InsufficientDataError):
        concatenate([np.zeros((5, 3)), np.zeros((5, 4))])
