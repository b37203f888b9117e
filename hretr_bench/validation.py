"""Input checks shared by the model, the records and the entry points."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np


def as_vector(name: str, value, size: int) -> np.ndarray:
    """``value`` as a finite float array of shape (size,), or ``ValueError`` naming ``name``."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be {size} numbers, got a string")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = [i for i in range(size) if not math.isfinite(arr[i])]
        raise ValueError(f"{name} contains NaN or inf at index {bad}")
    return arr


def as_positive(name: str, value) -> float:
    """``value`` as a finite positive float, or ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite positive number, got {value}")
    return value


def as_count(name: str, value) -> int:
    """``value`` as a positive integer, or ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be at least 1, got {value}")
    return int(value)
