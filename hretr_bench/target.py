"""The task a solver is given: a tip position and, optionally, an end normal."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hretr_bench import geometry as geo
from hretr_bench.validation import InputError, as_vector


@dataclass(frozen=True, init=False)
class Target:
    """Tip position and optional end normal, in the base frame.

    Args:
        position: P_t [m], (3,).
        normal: Desired normal of the last moving platform, (3,), non-zero; it is stored
            normalised. ``None`` asks for the position only.
    """

    position: np.ndarray
    normal: np.ndarray | None

    def __init__(self, position, normal=None) -> None:
        p = as_vector("target position", position, 3)
        p.setflags(write=False)
        n = None
        if normal is not None:
            n = as_vector("target normal", normal, 3)
            norm = math.sqrt(geo.dot3(n, n))  # no BLAS: the same bits on every CPU
            if norm < 1e-12:
                raise InputError("target normal must be non-zero")
            n = n / norm
            n.setflags(write=False)
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "normal", n)

    @classmethod
    def _of_unit(cls, position: np.ndarray, normal: np.ndarray | None) -> Target:
        """A target from an already validated position and unit normal (a row of a
        :class:`~hretr_bench.problem.BatchProblem`, normalised as here), stored as given:
        normalising a unit vector again can move its last bit."""
        target = object.__new__(cls)
        p = np.array(position, dtype=float)
        p.setflags(write=False)
        n = None if normal is None else np.array(normal, dtype=float)
        if n is not None:
            n.setflags(write=False)
        object.__setattr__(target, "position", p)
        object.__setattr__(target, "normal", n)
        return target

    def __repr__(self) -> str:
        n = None if self.normal is None else self.normal.tolist()
        return f"Target(position={self.position.tolist()}, normal={n})"
