"""Whitespace-separated numbers from text, strictly: np.fromstring without its silent partial reads.

Both mesh readers (obj.py, ply.py) parse their numbers here, at C speed with correctly rounded floats.
"""
import warnings

import numpy as np


def parse_numbers(text: bytes, dtype) -> np.ndarray | None:
    """Every whitespace-separated number of ``text`` as ``dtype``, or None if a token is not one.

    np.fromstring alone stops at the first token that is not a number and returns what it read
    (numpy < 2, with a DeprecationWarning) or raises ValueError (numpy 2), and it reads a text of
    blanks only as one garbage value: here the first is None and the second an empty array.
    Integers beyond int64 saturate (strtoll's behaviour); a caller that cannot accept that checks
    for the limits.
    """
    if not text or text.isspace():
        return np.zeros(0, dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return np.fromstring(text, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
