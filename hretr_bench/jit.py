"""A one-line notice on stderr when the package's numba kernels compile.

The compiled loops (FABRIK, DLS, the limit projection, the judge's worst margin) are
compiled on first use and cached on disk (numba's ``cache=True``, next to the sources or in
``NUMBA_CACHE_DIR``): on a fresh install the first solve compiles for about a minute on
2 cores, while a later process loads the cache in about a second. So that such a first call
does not look hung, the first real compile of one of this package's functions in a
process (a cache miss, numba's ``numba:compile`` event; never a cache load) prints
:data:`NOTICE` once on stderr.

numba's cache checks each function against its own source file only, so a kernel that calls
or inlines a function of another module (every compiled path calls :mod:`hretr_bench.core`)
would keep its old code when only that module changed, as after a ``git pull`` into an
editable install. :func:`drop_stale_caches` therefore fingerprints the package's compiled
modules together, and the first import of this module in a process drops every one of
their cache files when the fingerprint is not the one they were compiled with.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
import threading
from pathlib import Path

from numba.core import caching, event

# The modules holding the package's compiled functions, and those whose constants they read
# (numba freezes a global at compile time), by package: their caches are kept or dropped
# together.
COMPILED = {
    "hretr_bench": ("core", "margins", "distance", "parameters", "geometry", "jit"),
    "hretr_bench.solvers": (
        "_codes",
        "_shared",
        "_linalg",
        "admissible",
        "_avoid_kernel",
        "_fabrik_kernel",
        "_dls_kernel",
        "_polish",
        "dls_qp",
        "sqp",
    ),
}
_STAMP = "hretr_bench-compiled-sources.sha256"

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


def _sources() -> list[Path]:
    files = []
    for package, names in COMPILED.items():
        spec = importlib.util.find_spec(package)  # the package's folder, not imported
        folder = Path(next(iter(spec.submodule_search_locations)))
        files += [folder / f"{name}.py" for name in names]
    return files


def _cache_folder(source: Path) -> Path:
    """Where numba caches the functions of ``source`` (its own locator's choice: beside
    the source, ``NUMBA_CACHE_DIR``, or the user's cache folder)."""
    namespace: dict = {}
    exec(compile("def _probe():\n    pass\n", str(source), "exec"), namespace)  # noqa: S102
    return Path(caching.CompileResultCacheImpl(namespace["_probe"])._locator.get_cache_path())


def drop_stale_caches(sources: list[Path] | None = None) -> bool:
    """Drop the numba cache files of ``sources`` (the package's compiled modules,
    :data:`COMPILED`, by default) unless they were written for these sources (their
    SHA-256, together, recorded beside the first one's cache); returns whether any were
    dropped."""
    sources = _sources() if sources is None else [Path(source) for source in sources]
    digest = hashlib.sha256()
    for source in sources:
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    fingerprint = digest.hexdigest()
    stamp = _cache_folder(sources[0]) / _STAMP
    try:
        if stamp.read_text() == fingerprint:
            return False
    except OSError:
        pass
    dropped = False
    for source in sources:
        folder = _cache_folder(source)
        for pattern in (f"{source.stem}.*.nbi", f"{source.stem}.*.nbc"):
            for path in folder.glob(pattern):
                try:
                    path.unlink()
                    dropped = True
                except OSError:  # another process dropped it first
                    pass
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(fingerprint)
    except OSError:  # a read-only cache: numba recompiles in memory, as it would anyway
        pass
    return dropped


drop_stale_caches()
