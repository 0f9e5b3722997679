"""The engine in this process, its task split and its refusals (no cluster started here;
test_engine_cluster.py runs the Dask paths)."""
from __future__ import annotations

import operator
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tether_hil.offline.engine import (CONNECT_TIMEOUT_S, TASK_TRAJECTORIES, Engine,
                                       EngineSettings, run_tasks, split)
from tether_rig.errors import ConfigError

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
TETHER_HIL = Path(sys.executable).parent / 'tether-hil'


def test_in_process_results_come_in_task_order_with_a_report_per_task():
    seen = []
    assert run_tasks(operator.sub, [(i, 1) for i in range(5)], EngineSettings(),
                     lambda done, total: seen.append((done, total))) == [-1, 0, 1, 2, 3]
    assert seen == [(i, 5) for i in range(0, 6)]  # 0: before the first task


def test_a_tasks_own_error_reaches_the_caller_as_itself():
    with pytest.raises(ConfigError, match=r'^split\(0, 3\): need n >= 1 and size >= 1$'):
        run_tasks(split, [(4, 3), (0, 3)], EngineSettings())


@pytest.mark.parametrize('n, size', [(1, 1), (7, 3), (10, 5), (2501, TASK_TRAJECTORIES),
                                     (10_000, TASK_TRAJECTORIES)])
def test_split_covers_every_row_once_in_near_equal_tasks_of_at_most_size(n, size):
    parts = split(n, size)
    assert np.array_equal(np.concatenate(parts), np.arange(n))
    lengths = [p.size for p in parts]
    assert max(lengths) <= size and max(lengths) - min(lengths) <= 1
    assert len(parts) == -(-n // size)  # as few tasks as the size allows


@pytest.mark.parametrize('changes, message', [
    ({'jobs': 0}, 'jobs = 0: must be an integer >= 1'),
    ({'jobs': True}, 'jobs = True: must be an integer >= 1'),
    ({'scheduler': ' '}, "scheduler = ' ': must be an address such as tcp://127.0.0.1:8786"),
])
def test_bad_settings_are_refused(changes, message):
    with pytest.raises(ConfigError, match=f'^{message}$'):
        EngineSettings(**changes)


def test_run_outside_its_with_block_is_refused():
    with pytest.raises(RuntimeError, match='outside its with block'):
        Engine(EngineSettings(jobs=2)).run(operator.neg, [(1,)])


def test_a_malformed_scheduler_address_is_one_line_exit_2(tmp_path):
    done = subprocess.run([str(TETHER_HIL), 'roa', '--params-file', str(CONFIG), '--samples',
                           '2', '--orbits', '1', '--scheduler', 'no-port-here', '-o',
                           str(tmp_path / 'r.png')], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        "tether-hil: error: scheduler 'no-port-here': not an address such as "
        "tcp://127.0.0.1:8786 (missing port number in address 'no-port-here')"]


def test_an_unreachable_scheduler_is_one_line_exit_2(tmp_path):
    with socket.socket() as closed:  # bound, never listening: connections are refused
        closed.bind(('127.0.0.1', 0))
        address = f'tcp://127.0.0.1:{closed.getsockname()[1]}'
        # the deadline is a hang's, not a performance bound: the engine gives up at 10 s
        done = subprocess.run([str(TETHER_HIL), 'roa', '--params-file', str(CONFIG),
                               '--samples', '2', '--orbits', '1', '--scheduler', address,
                               '-o', str(tmp_path / 'r.png')], capture_output=True, text=True,
                              timeout=CONNECT_TIMEOUT_S + 120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f'tether-hil: error: scheduler {address}: no dask scheduler '
                               f'answered within {CONNECT_TIMEOUT_S:g} s (')
    assert not (tmp_path / 'r.png').exists()
