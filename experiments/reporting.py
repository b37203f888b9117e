"""What every experiment's output shares: the column vocabulary, provenance, one writer.

Every table in ``results/`` uses the columns of :data:`COLUMNS` (listed again, for readers,
in ``results/README.md``), plus two patterns: ``paper_<column>`` is the paper's printed value
of ``<column>``, and ``q<j>`` is joint angle j [rad] in the robot's order. :func:`write_tables`
refuses a column outside the vocabulary, so a table cannot invent one.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

PACKAGES = ("hretr-bench", "pin", "casadi", "numpy", "scipy", "pandas", "matplotlib", "numba")

# The one column vocabulary: name -> meaning (SI units unless the name says otherwise).
COLUMNS = {
    # what was solved
    "case": "name of a target or timing case",
    "target_id": "index of a target in its seeded set",
    "trajectory": "trajectory number (1: vertical normal, 2: normal tilted outward)",
    "point": "index of a point along a trajectory",
    "start": "start configuration: `straight` or `near` (the true angles plus noise)",
    "tilt_deg": "end-normal tilt of a trajectory or sweep target from the axis, outward [deg]",
    "eps_mm": "position tolerance epsilon [mm], as the paper prints it",
    "n_modules": "modules in the trunk",
    "module": "module number, 1 at the base",
    "iteration": "iteration number, from 1",
    "leg_frames": "the robot's leg-frame model: `chain` (physical U-joint chain) or `paper`",
    "source": "what a configuration was rebuilt from: the paper's printed `centres` or `angles`",
    "height_m": "height of a trajectory's circle above the base [m]",
    "azimuth_deg": "azimuth of a sweep target's vertical half-plane, from x [deg]",
    "target_r_m": "sweep target's distance from the trunk's axis [m]",
    "target_z_m": "sweep target's height above P1, the fixed U joint of module 1 [m]",
    # who solved it
    "solver": "registry name of the solver (`hretr_bench.solvers.available()`); `any` in "
    "the sweep's tables: some solver converged (the constrained workspace)",
    "run": "label of a solver with its settings (e.g. `fabrik-cone`: FABRIK, cone rule only)",
    "variant": "FABRIK's reading of where the leg rules act: `both`, `backward`, `cone`",
    "delta_theta_deg": "FABRIK's Delta-theta step [deg]",
    "refine": "FABRIK brackets the limit exactly after its Delta-theta steps",
    # the judged outcome of one solve
    "converged": "the shared model confirms tip, normal and (if enforced) every limit",
    "reached": "tip and normal within tolerance by the shared FK, whatever the limits",
    "worst_limit": "the limit broken most: kind, module, leg (a summary: the kind most often)",
    "broken_limit": "kind of the limit an answer breaks most (leg_length, leg_u, ...); '' if none",
    "broken_limits": "the kinds of limit broken along a path, space-separated; '' if none",
    "restarts": "restarts of the framework's policy allowed (0: the solver alone)",
    "stages": "a solver's own stages, '>'-joined (fabrik>dls, sqp>dls-qp>...); '' if one",
    "unaided_rate": "fraction converged without handing the target to another solver",
    "status": "judged status: converged, infeasible, max_iterations, stalled, unreachable, failed",
    "iterations": "iterations the solver ran",
    "time_s": "wall time of the solver call, without the framework's judging [s]",
    "build_time_s": "one-off build time included in nothing else (IPOPT's NLP) [s]",
    "position_error_m": "tip position error ||P_n - P_t|| from Pinocchio FK [m]",
    "normal_error_rad": "angle between end normal and target normal [rad]",
    "worst_margin": "smallest margin of every limit (rad for angles, m for lengths); < 0 broken",
    "constraints_ok": "every limit holds (margin >= -1e-12; a clearance >= -1e-9 m)",
    "joint_step_rad": "largest change of one joint from the previous point's answer [rad]",
    # a configuration, module by module
    "phi_x_deg": "module's angle about x, in the paper's convention [deg]",
    "phi_y_deg": "module's angle about y, in the paper's convention [deg]",
    "spin_deg": "spin delta_k of a moving leg frame about its normal, against a U joint [deg]",
    "theta_deg": "module's central U-joint bend [deg]",
    "x_m": "moving-platform centre P_k, x [m]",
    "y_m": "moving-platform centre P_k, y [m]",
    "z_m": "moving-platform centre P_k, z [m]",
    "leg1_m": "length of leg 1 [m]",
    "leg2_m": "length of leg 2 [m]",
    "leg3_m": "length of leg 3 [m]",
    "centre_distance_mm": "distance of P_k from the paper's printed centre [mm]",
    "leg_error_mm": "largest |leg length - the paper's printed one| of the module [mm]",
    "angle_error_deg": "largest |phi - the paper's printed phi| of the module [deg]",
    "leg": "leg number within its module, 1 to 3",
    "length_m": "length of one leg: what its actuator is sent [m]",
    "leg_min_m": "shortest admissible leg, the sleeve l_b [m] (Eq. 14)",
    "leg_max_m": "longest admissible leg, l_b + l_r [m] (Eq. 14)",
    "stroke_margin_m": "distance of a leg's length to its stroke's nearer end; < 0 outside [m]",
    # aggregates over solves
    "n_targets": "targets (or points) aggregated",
    "n_converged": "of those, converged",
    "n_samples": "timed repetitions",
    "success_rate": "fraction converged",
    "reached_rate": "fraction reached",
    "total_iterations": "iterations summed over the targets",
    "total_time_s": "time_s summed over the targets [s]",
    "median_time_s": "median time_s [s]",
    "p95_time_s": "95th percentile of time_s [s]",
    "median_iterations": "median iterations",
    "p95_iterations": "95th percentile of iterations",
    "median_position_error_m": "median position_error_m [m]",
    "p95_position_error_m": "95th percentile of position_error_m [m]",
    "max_position_error_m": "largest position_error_m [m]",
    "min_worst_margin": "smallest worst_margin",
    "max_joint_step_rad": "largest joint_step_rad [rad]",
    "n_violating": "answers that break a limit",
    "median_time_per_iteration_s": "median of time_s / iterations [s]",
    "time_per_iteration_s": "time per iteration [s]",
    "throughput_per_s": "targets solved per second",
    "workers": "threads a batch ran on; a sweep's Dask workers",
    "in_reach_rate": "fraction of targets within the geometric reach (no limit; normal given)",
    "time_per_target_s": "a sweep's task time per target: solve, judging, task set-up [s]",
    "wall_time_s": "wall time of a whole run [s]",
    "start_time_s": "time to start or reach a Dask cluster and warm its workers up [s]",
    "efficiency": "parallel efficiency: busy time over wall time times workers",
    "task_size": "targets per sweep task (one Parquet partition)",
    "bytes_per_row": "a sweep dataset's Parquet size on disk per row [bytes]",
    "ratio_to_fabrik": "median time over FABRIK's in the same case",
    "warm_up_s": "first call, compilation or build included [s]",
    "mode": "how a peer ran: `adapter` (through solve()) or `direct` (its library's own call)",
    "reason": "why a run wrote no row (a peer's runner that failed)",
    "setting": "an option setting measured (its name in the report)",
    "lost_converged": "targets the default setting converges on and this one does not",
    "same_as_default": "every solve took the default setting's iterations to its status",
    "normalised_margin": "the worst of an answer's normalised margins (each limit's margin "
    "over the half-width of its range: 1 mid-range, 0 on the limit)",
    "min_normalised_margin": "the smallest worst normalised margin among the answers found",
    "median_normalised_margin": "the median worst normalised margin",
    "bend_rad": "total bend, the sum of the modules' central U-joint angles [rad]",
    "motion_rad": "joint-space distance from the straight configuration [rad]",
    "n_distinct": "distinct converged answers found (pairwise >= 0.05 rad apart)",
    "median_n_distinct": "the median of n_distinct",
    "n_distinct_8": "targets with at least 8 distinct converged answers",
    "margin_percentile": "share of the distinct answers whose margin is at most this one's",
    "median_margin_percentile": "the median of margin_percentile",
    "seed": "the seed a run's targets and scenes were drawn from",
    "family": "a scene family of the obstacles experiment: clutter, window, duct, path",
    "scene_given": "the solver was given the scene (False: solved without it, judged with it)",
    "clearance_m": "the smallest distance between the robot's bodies and the obstacles, by "
    "coal [m]; < 0 overlapping",
    "n_obstacles": "obstacles in the scene",
    "collision_free_rate": "fraction of answers every body of which keeps the safety distance",
    "min_clearance_m": "smallest clearance_m [m]",
    "min_converged_clearance_m": "smallest clearance_m of the converged answers [m]",
    "n_false_success": "answers judged converged nearer the obstacles than the safety "
    "distance, by coal beyond its 1e-9 m tolerance (must be 0)",
    "median_build_time_s": "median build_time_s [s]",
    # the distance core against coal
    "kind": "a distance benchmark row: body kind-obstacle kind, or a family's full body",
    "method": "the distance core's method for the kind (closed form, GJK/EPA, sweep)",
    "n_pairs": "body-obstacle pairs measured",
    "max_abs_error_m": "largest absolute difference of the core's distance from coal's [m]",
    "max_optimistic_m": "largest amount by which the core's distance exceeds coal's [m]",
    "core_ns_per_pair": "the distance core's time per pair, in its compiled loop [ns]",
    "coal_ns_per_pair": "coal's time per pair, in computeDistances (C++) [ns]",
    "coal_over_core": "coal_ns_per_pair over core_ns_per_pair",
    "polish_iterations": 'the margin polish\'s tries (polish="margin"), apart from the '
    "solver's iterations",
}
_PATTERNS = (re.compile(r"^q\d+$"), re.compile(r"^paper_(?P<column>\w+)$"))


def unknown_columns(columns) -> list[str]:
    """The names in ``columns`` that are neither in :data:`COLUMNS` nor of its patterns."""
    out = []
    for name in columns:
        if name in COLUMNS or _PATTERNS[0].match(name):
            continue
        paper = _PATTERNS[1].match(name)
        if paper and paper["column"] in COLUMNS:
            continue
        out.append(name)
    return out


# ---------------------------------------------------------------------- provenance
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


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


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


def logged_axes(axes, xlabel: str) -> None:
    """The framing of a figure's log-scaled panels: each its x label, a grid on every
    decade and a small legend."""
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)


def saved(fig, path: Path, dpi: int = 120) -> Path:
    """``fig`` laid out, written to ``path`` and closed."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 - the figures alone need it

    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def markdown_header(title: str, info: dict) -> str:
    """A Markdown heading followed by the provenance as a short list."""
    pkgs = ", ".join(f"{k} {v}" for k, v in info["packages"].items())
    return (
        f"# {title}\n\n"
        f"- generated: {info['date']}, commit {info['commit']}\n"
        f"- machine: {info['cpu']} ({info['cores']} cores available), {info['platform']}\n"
        f"- Python {info['python']}; {pkgs}\n"
    )


# ---------------------------------------------------------------------- the writer
def write_tables(
    tables: dict[str, pd.DataFrame],
    report: str | None,
    name: str,
    out_dir: Path,
    float_format: str = "%.12g",
) -> list[Path]:
    """Write each table as ``<key>.csv`` and the report as ``<name>.md`` into ``out_dir``.

    Every column must belong to the vocabulary (``ValueError`` naming the strays).
    """
    for key, df in tables.items():
        stray = unknown_columns(df.columns)
        if stray:
            raise ValueError(f"table {key}: columns outside the vocabulary: {stray}")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for key, df in tables.items():
        paths.append(out_dir / f"{key}.csv")
        df.to_csv(paths[-1], index=False, float_format=float_format)
    if report is not None:
        paths.append(out_dir / f"{name}.md")
        paths[-1].write_text(report)
    return paths
