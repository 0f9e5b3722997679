"""Shared pieces of the benchmarks: ROS isolation, child processes, statistics, machine facts.

Every wait here is bounded by a wall-clock deadline; every process is started here by a
:class:`tether_hil.rig.supervisor.Supervisor` and stopped by its own PID (SIGINT, then SIGKILL
after ``STOP_GRACE_S``), at the latest when the benchmark exits.
"""
from __future__ import annotations

import atexit
import os
import platform
import subprocess
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

from tether_hil.rig.supervisor import Child, Supervisor

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent
DEFAULT_PARAMS = REPO / 'config' / 'default.yaml'
STOP_GRACE_S = 10.0
NS_PER_S = 1_000_000_000
VERSIONED = ('ros-jazzy-rclpy', 'ros-rmw-fastrtps-cpp', 'ros-fastrtps', 'numpy', 'scipy',
             'mcap', 'PyYAML')


class BenchError(RuntimeError):
    """A benchmark could not produce its figure; the message says why."""


# --- child processes ------------------------------------------------------------------

_SUPERVISORS: dict[Path, Supervisor] = {}  # one per log folder; all stopped at exit


def start(name: str, args: Sequence[str], log_dir: Path, node: bool = False) -> Child:
    """``sys.executable args...`` with output to ``log_dir/name.log``, in its own session;
    ``node``: a rig node (it follows this process, see :mod:`tether_hil.rig.supervisor`)."""
    supervisor = _SUPERVISORS.setdefault(log_dir, Supervisor(log_dir, grace_s=STOP_GRACE_S))
    return supervisor.start(name, [sys.executable, *args], node=node)


def stop_all(children: Iterable[Child]) -> dict[str, Optional[int]]:
    """Stop each child in the given order; name -> exit status."""
    return {c.name: c.stop(STOP_GRACE_S) for c in children}


@atexit.register
def _stop_everything() -> None:
    for supervisor in _SUPERVISORS.values():
        supervisor.stop()


def descendants(pid: int) -> list[int]:
    """PIDs of the processes below ``pid`` (from /proc/PID/task/*/children)."""
    out, pending = [], [pid]
    while pending:
        parent = pending.pop()
        for task in Path(f'/proc/{parent}/task').glob('*'):
            try:
                kids = [int(k) for k in (task / 'children').read_text().split()]
            except OSError:
                continue
            out += kids
            pending += kids
    return out


def rss_bytes(pid: int) -> Optional[int]:
    """VmRSS of ``pid`` from /proc/PID/status; None once it has exited."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def cpu_seconds(pid: int) -> Optional[float]:
    """User + system CPU time of ``pid`` so far [s]; None once it has been reaped."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


# --- statistics -----------------------------------------------------------------------

@dataclass(frozen=True)
class Spread:
    """min / median / max of one figure over ``n`` repeats."""

    min: float
    median: float
    max: float
    n: int

    @classmethod
    def of(cls, values: Sequence[float]) -> 'Spread':
        if not values:
            raise BenchError('no values to summarise')
        v = np.asarray(values, dtype=float)
        return cls(float(v.min()), float(np.median(v)), float(v.max()), len(v))

    def fmt(self, digits: int = 3) -> str:
        def g(x: float) -> str:
            return f'{x:,.{digits}g}' if abs(x) < 10 ** digits else f'{x:,.0f}'
        return f'{g(self.min)} / **{g(self.median)}** / {g(self.max)}'


def percentiles(values: Sequence[float], qs: Sequence[float] = (50, 99)) -> list[float]:
    v = np.asarray(values, dtype=float)
    return [float(np.percentile(v, q)) for q in qs]


# --- machine facts --------------------------------------------------------------------

def cpu_model() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def git_commit() -> str:
    def git(*args: str) -> str:
        return subprocess.run(['git', '-C', str(REPO), *args], capture_output=True,
                              text=True, timeout=30).stdout.strip()
    try:
        commit = git('rev-parse', '--short=12', 'HEAD') or 'unknown'
        dirty = git('status', '--porcelain', '--untracked-files=no')
    except (OSError, subprocess.TimeoutExpired):
        return 'unknown'
    return commit + (' (with uncommitted changes)' if dirty else '')


def package_versions() -> dict[str, str]:
    out = {}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = 'not installed'
    return out


def machine() -> dict[str, str]:
    mem = 'unknown'
    try:
        for line in Path('/proc/meminfo').read_text().splitlines():
            if line.startswith('MemTotal:'):
                mem = f'{int(line.split()[1]) / 2 ** 20:.1f} GiB'
    except OSError:
        pass
    return {
        'CPU': cpu_model(),
        'cores': str(os.cpu_count()),
        'memory': mem,
        'OS': f'{platform.system()} {platform.release()}',
        'Python': platform.python_version(),
        'RMW': os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp (default)'),
        **package_versions(),
    }
