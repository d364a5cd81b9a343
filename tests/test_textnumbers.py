"""polyshade.textnumbers: np.fromstring made strict (no partial reads, no garbage for blank text)."""
import numpy as np
import pytest

from polyshade.textnumbers import parse_numbers


@pytest.mark.parametrize("text, dtype, expected", [
    (b"1 2\n3\t4 ", np.int64, [1, 2, 3, 4]),
    (b"0.5 -2e3\r\n7", np.float64, [0.5, -2000.0, 7.0]),
    (b"", np.float64, []),
    (b"  \n\t ", np.float64, []),   # np.fromstring alone gives one garbage value here
    (b" \n ", np.int64, []),
])
def test_numbers_are_read_whole(text, dtype, expected):
    values = parse_numbers(text, dtype)
    assert values.dtype == dtype
    np.testing.assert_array_equal(values, np.array(expected, dtype=dtype))


@pytest.mark.parametrize("text, dtype", [
    (b"1 2 x 4", np.float64),       # np.fromstring alone returns [1, 2] (numpy < 2) or raises
    (b"1 2.5 3", np.int64),
    (b"1 2 0x10", np.int64),
])
def test_a_token_that_is_not_a_number_gives_none(text, dtype):
    assert parse_numbers(text, dtype) is None
