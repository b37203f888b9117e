"""What the compiled loops share with their Python front ends, importable without numba:
FABRIK's symmetry break and the margin polish's settings and their check. The solvers'
settings classes use them when they are defined, so that choosing a solver's options (and
running FABRIK's plain NumPy implementation, ``backend="reference"``) loads no numba."""

from __future__ import annotations

import math

from hretr_bench.validation import InputError, as_choice, as_count, as_positive

# Bend added to every joint of a straight start whose target lies on the chain's axis
# (FABRIK's, one value for both of its implementations) [rad].
SYMMETRY_BREAK_RAD = 1e-3

# Refinements of the limit projection (solvers.admissible.project_modules) of the solvers that
# project a step back onto the limits; each narrows the admissible fraction of a step by 32.
PROJECTION_ROUNDS = 6

# Which of a target's answers the optimisers find (their ``objective``): the least motion
# from the start, the largest worst normalised margin, the least total bend
# (solvers._nlp.build_nlp writes each).
OBJECTIVES = ("motion", "margin", "bend")

POLISHES = ("margin",)  # the polishes a solver's ``polish`` setting takes
POLISH_MAX_ITER = 8  # the polish's tries at most, by default
POLISH_STEP_RAD = 0.1  # its first and largest step, by default [rad]


def check_polish_settings(settings) -> None:
    """Validate the polish fields of a solver's frozen settings (``polish``,
    ``polish_max_iter``, ``polish_step_rad``), storing them as validated."""
    if settings.polish is not None:
        as_choice("polish", settings.polish, POLISHES)
    tries = as_count("polish_max_iter", settings.polish_max_iter)
    step = as_positive("polish_step_rad", settings.polish_step_rad)
    if step > math.pi:
        raise InputError(f"polish_step_rad must be at most pi, got {step!r}")
    object.__setattr__(settings, "polish_max_iter", tries)
    object.__setattr__(settings, "polish_step_rad", step)
