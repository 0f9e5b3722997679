"""Issue 24: a stop signal at start-up, and ``run --overwrite`` never trading a good bag for a
worse one.

The programs are started plainly, as ``ros2 run`` and ``ros2 launch`` start them (their
console scripts, no supervisor blocking the stop signals, no parent to follow): a stop
signal during their imports was lost (the recorder ran on until a second one) or ended
them with a KeyboardInterrupt traceback.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path

import pytest

from tether_hil.rig.recorder_config import staging_dir
from tether_hil.rig.supervisor import Supervisor, followers

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
REFERENCE_BAG = Path(__file__).resolve().parents[2] / 'bags' / 'linear'
BIN = Path(sys.executable).parent
EXIT_TIMEOUT_S = 60.0  # a loaded machine: imports, the node built, then the stop
RUN_TIMEOUT_S = 120.0
RUN_GRACE_S = 90.0
POLL_S = 0.01


def program_args(program: str, tmp_path: Path) -> list[str]:
    args = [str(BIN / program), '--ros-args', '--params-file', str(CONFIG)]
    return args + (['-p', f'bag_path:={tmp_path / "bag"}'] if program == 'recorder' else [])


@pytest.mark.parametrize('delay_s', [0.1, 0.3, 0.6])
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('program', ['plant', 'controller', 'recorder'])
def test_a_stop_signal_during_start_up_stops_the_node_cleanly(
        tmp_path, program, signum, delay_s):
    with Supervisor(tmp_path / 'logs', grace_s=EXIT_TIMEOUT_S) as supervisor:
        node = supervisor.start(program, program_args(program, tmp_path))  # as ros2 run
        time.sleep(delay_s)
        node.popen.send_signal(signum)
        sent = time.monotonic()
        code = node.wait(EXIT_TIMEOUT_S)  # lost, it ran on: a TimeoutError
        took = time.monotonic() - sent
    out = node.output()
    assert code == 0, out
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out
    assert f'stopping: {signal.Signals(signum).name} received' in out, out
    if program == 'recorder':  # the bag it opened is finalised
        assert 'bag ' in out and ' closed: ' in out, out
    print(f'{program} stopped {took:.2f} s after the signal')


@pytest.mark.parametrize('delay_s', [0.1, 0.3, 0.5])
def test_ctrl_c_as_a_run_starts_is_one_line_and_130(tmp_path, delay_s):
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', [str(BIN / 'tether-hil'), 'run', '--params-file',
                                       str(CONFIG), '--orbits', '0.1', '--no-plot',
                                       '--bag', str(tmp_path / 'bag')])
        time.sleep(delay_s)
        run.popen.send_signal(signal.SIGINT)
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    out = run.output()
    assert 'Traceback' not in out, out
    lines = [line for line in out.splitlines() if not line.startswith('run: ')]
    if code == 130:  # still checking its input
        assert lines == ['tether-hil: interrupted (Ctrl-C)'], out
    else:  # a loaded machine: the nodes had started (README: exit 3, "interrupted")
        assert code == 3 and 'interrupted (Ctrl-C)' in out, out


def node_pid(run_pid: int, module: str):
    found = [pid for pid, argv in followers(run_pid).items() if module in argv]
    return found[0] if found else None


def overwrite_run(tmp_path: Path, *extra: str) -> tuple[Supervisor, object, Path]:
    bag_dir = tmp_path / 'bag'
    shutil.copytree(REFERENCE_BAG, bag_dir)
    supervisor = Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S)
    run = supervisor.start('run', [sys.executable, '-m', 'tether_hil.cli', 'run',
                                   '--params-file', str(CONFIG), '--orbits', '20', '--no-plot',
                                   '--bag', str(bag_dir), '--overwrite', *extra])
    return supervisor, run, bag_dir


def wait_for(condition, run, what: str):
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while time.monotonic() < deadline:
        found = condition()
        if found:
            return found
        if not run.running():
            pytest.fail(f'the run ended before {what}:\n{run.output()}')
        time.sleep(POLL_S)
    pytest.fail(f'no {what} after {RUN_TIMEOUT_S:g} s:\n{run.output()}')


def assert_old_bag_kept(run, code: int, bag_dir: Path, old: str, digest) -> None:
    out = run.output()
    assert code == 3, out
    assert digest(bag_dir) == old, out  # byte for byte
    assert f'the old bag {bag_dir} is kept' in out, out
    assert 'PASS' not in out and 'FAIL' not in out, out  # no report of the old bag


@pytest.mark.parametrize('target', ['plant', 'controller'])
def test_a_node_killed_at_start_up_keeps_the_old_bag(tmp_path, folder_digest, target):
    """It left an empty, finalised bag in place of the old one ("holds no states")."""
    module = {'plant': 'tether_sim.node', 'controller': 'tether_controller.node'}[target]
    old = folder_digest(REFERENCE_BAG)
    supervisor, run, bag_dir = overwrite_run(tmp_path)
    with supervisor:
        pid = wait_for(lambda: node_pid(run.pid, module), run, f'{target} process')
        os.kill(pid, signal.SIGKILL)
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    assert_old_bag_kept(run, code, bag_dir, old, folder_digest)
    assert not staging_dir(bag_dir).parent.exists()


def test_a_recorder_killed_under_overwrite_reports_no_checks(tmp_path, folder_digest):
    """It printed the old bag's checks ("PASS planned length ...") as the run's; ``--json``
    now says ``checks: null`` and ``bag_replaced: false``."""
    old = folder_digest(REFERENCE_BAG)
    supervisor, run, bag_dir = overwrite_run(tmp_path, '--json')
    with supervisor:
        staged = staging_dir(bag_dir)
        wait_for(lambda: sum(p.stat().st_size for p in staged.glob('*.mcap')) > 30_000, run,
                 'growing bag')
        os.kill(node_pid(run.pid, 'tether_hil.rig.recorder'), signal.SIGKILL)
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    assert_old_bag_kept(run, code, bag_dir, old, folder_digest)
    out = run.output()
    result = json.loads(out[out.index('{'):out.rindex('}') + 1])
    assert result['checks'] is None and result['bag_replaced'] is False, out
    assert result['reason'].startswith('recorder exited early with status -9'), out
