"""Shared pieces of the benchmarks: ROS isolation, child processes, statistics, machine facts.

Every wait here is bounded by a wall-clock deadline; every process is started here and
stopped by its own PID (SIGINT, then SIGKILL after ``STOP_GRACE_S``).
"""
from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

from tether_hil import rosenv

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

@dataclass
class Child:
    """A process this benchmark started, with its combined output in ``log``."""

    name: str
    popen: subprocess.Popen
    log: Path
    started_ns: int  # time.time_ns() just before the start (the log stamps use that clock)
    started_mono: float

    @property
    def pid(self) -> int:
        return self.popen.pid

    def exited(self) -> Optional[int]:
        """The exit status once the process has ended, else None.

        The process is not reaped (WNOWAIT), so its /proc entry, with its final CPU times,
        stays readable until :meth:`stop`.
        """
        if self.popen.returncode is not None:
            return self.popen.returncode
        info = os.waitid(os.P_PID, self.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        if info is None:
            return None
        return info.si_status if info.si_code == os.CLD_EXITED else -info.si_status

    def running(self) -> bool:
        return self.exited() is None

    def output(self) -> str:
        try:
            return self.log.read_text(errors='replace')
        except OSError:
            return ''

    def tail(self, lines: int = 15) -> str:
        return '\n'.join(self.output().splitlines()[-lines:])

    def stop(self) -> Optional[int]:
        """SIGINT, then SIGKILL after ``STOP_GRACE_S``; the exit status."""
        return rosenv.stop_process(self.popen, STOP_GRACE_S)


def start(name: str, args: Sequence[str], log_dir: Path) -> Child:
    """``sys.executable args...`` with output to ``log_dir/name.log``."""
    log_dir.mkdir(parents=True, exist_ok=True)
    log = log_dir / f'{name}.log'
    with open(log, 'wb') as out:
        started_ns, started_mono = time.time_ns(), time.monotonic()
        popen = subprocess.Popen([sys.executable, *args], stdin=subprocess.DEVNULL,
                                 stdout=out, stderr=subprocess.STDOUT, env=dict(os.environ))
    return Child(name, popen, log, started_ns, started_mono)


def stop_all(children: Iterable[Child]) -> dict[str, Optional[int]]:
    """Stop each child in the given order; name -> exit status."""
    return {c.name: c.stop() for c in children}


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
