import numpy as np
import pytest

from eigenpose.arrays import frames_matrix, standardise
from eigenpose.exceptions import InsufficientDataError, NonFiniteDataError


def test_one_frame_becomes_a_row():
    assert frames_matrix([1.0, 2.0], "x").shape == (1, 2)


def test_nan_is_named_by_row_and_column():
    data = np.zeros((4, 3))
    data[2, 1] = np.nan
    with pytest.raises(NonFiniteDataError, match="row 2, column 1"):
        frames_matrix(data, "x")


def test_wrong_columns_and_too_few_rows():
    with pytest.raises(InsufficientDataError, match="columns"):
        frames_matrix(np.zeros((4, 3)), "x", columns=2)
    with pytest.raises(InsufficientDataError, match="at least 5"):
        frames_matrix(np.zeros((4, 3)), "x", min_rows=5)


def test_standardise_drops_still_columns():
    x = np.column_stack([np.arange(5.0), np.full(5, 3.0), [1.0, -1.0, 1.0, -1.0, 1.0]])
    q, mean, std, moving = standardise(x)
    assert moving.tolist() == [True, False, True] and q.shape == (5, 2)
    np.testing.assert_allclose(q.mean(axis=0), 0, atol=1e-15)
    np.testing.assert_allclose(q.std(axis=0), 1)
    assert std[1] == 0 and mean[1] == 3
