"""The package's numba caches are dropped together when any compiled module changes."""

import importlib.util
import subprocess
import sys
import textwrap
from pathlib import Path

from hretr_bench import jit

RUN = """
import sys
from pathlib import Path
sys.path.insert(0, {folder!r})
from hretr_bench.jit import drop_stale_caches
print(drop_stale_caches([Path({folder!r}) / "kern_a.py", Path({folder!r}) / "kern_b.py"]))
from kern_a import f
print(f(1.0))
"""


def _run(folder) -> list[str]:
    code = RUN.format(folder=str(folder))
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return out.stdout.split()


def _callee(folder, step: float) -> None:
    (folder / "kern_b.py").write_text(
        textwrap.dedent(f"""
        from numba import njit

        @njit(cache=True)
        def g(x):
            return x + {step}
        """)
    )


def test_a_caller_is_recompiled_when_its_callee_changes(tmp_path):
    # numba checks a cached function against its own file only: f (kern_a.py) inlines
    # nothing of its own, and only kern_b.py changes
    (tmp_path / "kern_a.py").write_text(
        "from numba import njit\nfrom kern_b import g\n\n\n"
        "@njit(cache=True)\ndef f(x):\n    return g(x)\n"
    )
    _callee(tmp_path, 1.0)
    assert _run(tmp_path) == ["False", "2.0"]  # no caches yet: nothing to drop
    assert _run(tmp_path) == ["False", "2.0"]  # the caches match: loaded, not dropped
    _callee(tmp_path, 2.0)
    assert _run(tmp_path) == ["True", "3.0"]  # g changed: f's cache went with it
    assert _run(tmp_path) == ["False", "3.0"]


def test_the_fingerprint_covers_every_compiled_module():
    # every module of the package that defines a compiled function is fingerprinted
    sources = set(jit._sources())
    for package in jit.COMPILED:
        folder = Path(next(iter(importlib.util.find_spec(package).submodule_search_locations)))
        for path in folder.glob("*.py"):
            if "@njit" in path.read_text():
                assert path in sources, path
