"""Type checks for values a user types into a config or a YAML file (plain Python and NumPy, torch-free).

Python counts ``True`` as the int 1 and ``float("nan")`` as a float; neither is a count, a shift or a rate that a
user meant, so every check of such a value goes through these two. (NumPy's bool is neither Integral nor Real.)
"""

from __future__ import annotations

import math
from numbers import Integral, Real


def is_int(value) -> bool:
    """An int (Python or NumPy) that is not a bool."""
    return isinstance(value, Integral) and not isinstance(value, bool)


def is_finite_number(value) -> bool:
    """A finite int or float (Python or NumPy) that is not a bool."""
    if is_int(value):
        return True  # an int is finite; math.isfinite would overflow on one beyond a float's range
    return isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)


def as_python_number(value):
    """A checked NumPy scalar as the Python int or float it stands for (JSON and ``weights_only`` checkpoints
    take only Python numbers); anything else unchanged."""
    if is_int(value):
        return int(value)
    if isinstance(value, Real) and not isinstance(value, bool):
        return float(value)
    return value
