"""The status codes every compiled solver loop returns, and the :class:`Status` of each.

One table for all kernels (FABRIK's, DLS's), so that a code means the same thing whichever
loop returned it and is read back the same way.
"""

from __future__ import annotations

import numpy as np

from hretr_bench.result import Status

CONVERGED, MAX_ITERATIONS, STALLED = 0, 1, 2
# STATUS_OF_CODE[code]: the Status; STATUS_VALUES[codes]: their values, for a batch's array
STATUS_OF_CODE = (Status.CONVERGED, Status.MAX_ITERATIONS, Status.STALLED)
STATUS_VALUES = np.array([status.value for status in STATUS_OF_CODE])
