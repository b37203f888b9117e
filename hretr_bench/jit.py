"""A one-line notice on stderr when the package's numba kernels compile.

The compiled loops (FABRIK, DLS, the limit projection, the judge's worst margin) are
compiled on first use and cached on disk (numba's ``cache=True``, next to the sources or in
``NUMBA_CACHE_DIR``): on a fresh install the first solve compiles for about a minute on
2 cores, while a later process loads the cache in about a second. So that such a first call
does not look hung, the first real compile of one of this package's functions in a
process (a cache miss, numba's ``numba:compile`` event; never a cache load) prints
:data:`NOTICE` once on stderr.
"""

from __future__ import annotations

import sys
import threading

from numba.core import event

NOTICE = (
    "hretr-bench: compiling the solvers' numba kernels, once per installation "
    "(about a minute on 2 cores; later runs load them from numba's cache)"
)


class _CompileNotice(event.Listener):
    """Says :data:`NOTICE` when this package's first function starts compiling."""

    def __init__(self) -> None:
        self.said = False
        self._lock = threading.Lock()

    def on_start(self, ev) -> None:
        data = ev.data if isinstance(ev.data, dict) else {}
        function = getattr(data.get("dispatcher"), "py_func", None)
        if not str(getattr(function, "__module__", "")).startswith("hretr_bench"):
            return
        with self._lock:
            if self.said:
                return
            self.said = True
        print(NOTICE, file=sys.stderr, flush=True)

    def on_end(self, ev) -> None:
        pass


_NOTICE = _CompileNotice()
event.register("numba:compile", _NOTICE)
