"""Session-wide ROS isolation and node subprocesses for the whole suite.

``pytest_configure`` applies :func:`tether_hil.rosenv.isolated_env` to ``os.environ``
before any test runs, so rclpy in this process and every node it starts discover only each
other: localhost, a ROS_DOMAIN_ID reserved for this session, logs in a temporary folder.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Callable, Iterator, Optional

import pytest

from tether_hil import rosenv
from tether_hil.supervisor import Child, Supervisor, stop_process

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
            stop_process(popen, PROGRAM_STOP_GRACE_S)
            raise
        return subprocess.CompletedProcess(args, popen.returncode, out, err)
    return run


@pytest.fixture
def start_node(tmp_path: Path) -> Iterator:
    """``start_node('plant', params_file, *ros_args)`` runs a console script of the package.

    The script is looked up next to ``sys.executable`` (``pip install .`` puts it in the
    venv's bin/). It runs under a :class:`tether_hil.supervisor.Supervisor` (its own
    session, log in ``tmp_path``, it follows this process), which stops every process
    started here, and only those, at teardown (SIGINT, SIGKILL after ``STOP_GRACE_S``).
    """
    with Supervisor(tmp_path / 'logs', grace_s=STOP_GRACE_S) as supervisor:
        def start(executable: str, params_file: Optional[Path] = None,
                  *ros_args: str) -> Child:
            program = Path(sys.executable).parent / executable
            if not program.exists():
                pytest.fail(f'{program} not found: the package is not installed in this '
                            'environment; run the tests with ./dev test')
            args = [str(program), '--ros-args']
            if params_file is not None:
                args += ['--params-file', str(params_file)]
            return supervisor.start(executable, args + list(ros_args), node=True)

        yield start
