import numpy as np
import pytest

from eigenpose.arrays import frames_matrix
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
