"""What a results table records about where and with what it was made."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

PACKAGES = ("hretr-bench", "pin", "casadi", "numpy", "scipy", "pandas", "matplotlib")


def cpu_name() -> str:
    """The CPU model as the OS reports it (falls back to ``platform.processor()``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git(*args: str) -> str:
    root = Path(__file__).resolve().parent.parent
    return subprocess.run(
        ["git", *args], cwd=root, capture_output=True, text=True, check=True, timeout=10
    ).stdout.strip()


def git_commit() -> str:
    """The checkout's commit (with ``-dirty`` if it has changes), or ``unknown``."""
    try:
        rev = _git("rev-parse", "--short", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("-dirty" if dirty else "")


def provenance() -> dict:
    """Versions, interpreter, machine and date for a results header."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return {
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "commit": git_commit(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_name(),
        "cores": _cores(),
        "packages": versions,
    }


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def markdown_header(title: str, info: dict | None = None) -> str:
    """A Markdown heading followed by the provenance as a short list."""
    info = provenance() if info is None else info
    pkgs = ", ".join(f"{k} {v}" for k, v in info["packages"].items())
    return (
        f"# {title}\n\n"
        f"- generated: {info['date']}, commit {info['commit']}\n"
        f"- machine: {info['cpu']} ({info['cores']} cores available), {info['platform']}\n"
        f"- Python {info['python']}; {pkgs}\n"
    )
