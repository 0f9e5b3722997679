"""Session-wide ROS isolation and node subprocesses for the whole suite.

``pytest_configure`` applies :func:`tether_hil.rosenv.isolated_env` to ``os.environ``
before any test runs, so rclpy in this process and every node it starts discover only each
other: localhost, a ROS_DOMAIN_ID reserved for this session, logs in a temporary folder.
"""
from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional

import pytest

from tether_hil import rosenv

STOP_GRACE_S = 5.0  # SIGINT, then SIGKILL after this long
PROGRAM_STOP_GRACE_S = 90.0  # a program stopping its own nodes (15 s each) and its bag


def pytest_configure(config: pytest.Config) -> None:
    rosenv.isolate_this_process()


def pytest_report_header(config: pytest.Config) -> list[str]:
    import tether_sim
    return [f'tether_sim from {Path(tether_sim.__file__).parent}',
            f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]} '
            f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]} '
            f'ROS_LOG_DIR={os.environ["ROS_LOG_DIR"]}']


@dataclass
class NodeProcess:
    """A node started by a test: its process and its combined stdout/stderr file."""

    name: str
    popen: subprocess.Popen
    log: Path
    args: list[str] = field(default_factory=list)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def output(self) -> str:
        return self.log.read_text(errors='replace')

    def running(self) -> bool:
        return self.popen.poll() is None

    def wait(self, timeout: float) -> int:
        """Exit status; fails the test if the process is still running after ``timeout``."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
        pytest.fail(f'{self.name} (pid {self.pid}) still running after {timeout} s; '
                    f'output:\n{self.output()}')

    def stop(self) -> Optional[int]:
        """SIGINT, then SIGKILL after ``STOP_GRACE_S``; the exit status."""
        return rosenv.stop_process(self.popen, STOP_GRACE_S)


@pytest.fixture
def run_program() -> Callable[..., subprocess.CompletedProcess]:
    """``run_program(args, timeout)``: run a program to its end, output captured.

    On a timeout, Ctrl-C or a test failure meanwhile it gets SIGINT first, so a program
    that starts node processes of its own (``tether-hil run``, the benchmarks) stops them,
    and SIGKILL only after ``PROGRAM_STOP_GRACE_S``.
    """
    def run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
        popen = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        try:
            out, err = popen.communicate(timeout=timeout)
        except BaseException:
            rosenv.stop_process(popen, PROGRAM_STOP_GRACE_S)
            raise
        return subprocess.CompletedProcess(args, popen.returncode, out, err)
    return run


@pytest.fixture
def start_node(tmp_path: Path) -> Iterator:
    """``start_node('plant', params_file, *ros_args)`` runs a console script of the package.

    The script is looked up next to ``sys.executable`` (``pip install .`` puts it in the
    venv's bin/). Every process started here, and only those, is stopped at teardown.
    """
    started: list[NodeProcess] = []

    def start(executable: str, params_file: Optional[Path] = None,
              *ros_args: str) -> NodeProcess:
        program = Path(sys.executable).parent / executable
        if not program.exists():
            pytest.fail(f'{program} not found: the package is not installed in this '
                        'environment; run the tests with ./dev test')
        args = [str(program), '--ros-args']
        if params_file is not None:
            args += ['--params-file', str(params_file)]
        args += list(ros_args)
        log = tmp_path / f'{executable}-{len(started)}.log'
        with log.open('w') as out:
            popen = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=out,
                                     stderr=subprocess.STDOUT, env=dict(os.environ))
        node = NodeProcess(executable, popen, log, args)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()
