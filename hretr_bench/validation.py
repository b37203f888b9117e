"""Input checks shared by the model, the records, the entry points and the command line.

Each returns the value in its canonical form or raises :class:`InputError` (a
``ValueError``) naming the argument.
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np


class InputError(ValueError):
    """Bad input to the public API or the command line: raised before any work, its message
    naming the argument. A ``ValueError``, as documented; the command line reports it in one
    line on stderr with exit status 2, while any other exception is a bug and shows as one."""


# The largest iteration cap any solver takes: IPOPT counts iterations in a C int.
MAX_ITER_CAP = 2**31 - 1


def _float_array(name: str, value, expected: str) -> np.ndarray:
    """``value`` as a float array, refusing strings and complex values; ``expected`` says what
    ``name`` must be, for the message."""
    if isinstance(value, (str, bytes)):
        raise InputError(f"{name} must be {expected}, got a string")
    if np.iscomplexobj(value):
        raise InputError(f"{name} must be real numbers, got complex values")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {expected}, got {value!r}") from None


def as_vector(name: str, value, size: int) -> np.ndarray:
    """``value`` as a finite float array of shape (size,), or ``ValueError`` naming ``name``."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == (size,)
        and math.isfinite(float(value.sum()))
    ):  # the common case, a solver's answer: one check (a sum is finite iff every entry is,
        # barring an overflow of finite entries, which the full check below then names)
        return value
    arr = _float_array(name, value, f"{size} numbers")
    if arr.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = [i for i in range(size) if not math.isfinite(arr[i])]
        raise InputError(f"{name} contains NaN or inf at index {bad}")
    return arr


def as_rows(name: str, value, width: int, count: int | None = None) -> np.ndarray:
    """``value`` as a finite, C-contiguous float array of shape (N, width).

    ``count`` fixes N; ``ValueError`` naming ``name`` for another shape or a non-finite entry.
    """
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 2
        and value.shape[1] == width
        and value.shape[0] > 0
        and (count is None or value.shape[0] == count)
        and value.flags.c_contiguous
        and math.isfinite(float(value.sum()))
    ):  # the common case, a float array as it should be: one check (as_vector's)
        return value
    arr = _float_array(name, value, f"an array of shape (N, {width})")
    if arr.ndim != 2 or arr.shape[1] != width or (count is not None and arr.shape[0] != count):
        want = f"({'N' if count is None else count}, {width})"
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    if arr.shape[0] == 0:
        raise InputError(f"{name} is empty: give at least one row of {width} numbers")
    if not np.all(np.isfinite(arr)):
        rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[:5].tolist()
        raise InputError(f"{name} contains NaN or inf (rows {rows})")
    return np.ascontiguousarray(arr)


def unit_rows(name: str, rows: np.ndarray) -> np.ndarray:
    """``rows`` (N, 3) scaled to unit length; ``ValueError`` naming ``name`` for a zero row.
    Each row is normalised as :class:`~hretr_bench.Target` normalises its normal: the sum
    of squares in index order, no BLAS."""
    squares = rows * rows
    norms = np.sqrt(squares[:, 0] + squares[:, 1] + squares[:, 2])
    if norms.min() < 1e-12:
        zero = np.flatnonzero(norms < 1e-12)[:5].tolist()
        raise InputError(f"{name} must be non-zero (rows {zero})")
    return rows / norms[:, None]


def as_finite(name: str, value) -> float:
    """``value`` as a finite float, or ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InputError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name} must be finite, got {value}")
    return value


def as_non_negative(name: str, value) -> float:
    """``value`` as a finite float >= 0, or ``ValueError`` naming ``name``."""
    value = as_finite(name, value)
    if value < 0:
        raise InputError(f"{name} must be a finite number >= 0, got {value}")
    return value


def as_positive(name: str, value) -> float:
    """``value`` as a finite positive float, or ``ValueError`` naming ``name``."""
    value = as_finite(name, value)
    if value <= 0:
        raise InputError(f"{name} must be a finite positive number, got {value}")
    return value


def as_in_range(name: str, value, low: float, high: float) -> float:
    """``value`` as a finite float in (low, high], or ``ValueError`` naming ``name``."""
    value = as_finite(name, value)
    if not low < value <= high:
        raise InputError(f"{name} = {value} is outside ({low:.6g}, {high:.6g}]")
    return value


def as_count(name: str, value, maximum: int | None = None) -> int:
    """``value`` as an integer in [1, maximum], or ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if value < 1:
        raise InputError(f"{name} must be at least 1, got {value}")
    if maximum is not None and value > maximum:
        raise InputError(f"{name} must be at most {maximum:,}, got {value:,}")
    return int(value)


def as_natural(name: str, value) -> int:
    """``value`` as an integer >= 0 (a count that may be zero, a seed), or ``ValueError``
    naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InputError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


def as_choice(name: str, value, choices) -> str:
    """``value`` if it is one of ``choices`` (strings), or ``ValueError`` listing them."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{name} must be one of {tuple(choices)}, got {value!r}")
    return value


def as_flag(name: str, value) -> bool:
    """``value`` as a bool (``True``/``False`` or NumPy's), or ``ValueError`` naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)
