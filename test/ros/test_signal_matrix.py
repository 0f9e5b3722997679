"""Signals never cost a bag and never orphan a node: {SIGINT, SIGINT twice, SIGTERM, SIGHUP}
x {the run, its process group, each node} x {start-up, running, stopping}.

Each cell is one short ``tether-hil run --overwrite`` onto a copy of an old bag, so that it
can end with the old bag intact or a finalised new one, never with neither. The phases:

* start-up: the target process exists, before the loop (a node is still importing: a
  supervised node starts with the stop signals blocked until its runtime handles them);
* running: the new bag (in its staging folder) has grown past ``RUNNING_BYTES``;
* stopping: the plant has made its last step and exited, the run is stopping the others
  (the plant itself is gone: no cell).

Each cell checks: no process that follows the run (``TETHER_HIL_PARENT_PID``) is left when
it has exited; the bag is the old one byte for byte or a finalised new one (the seeking
reader opens it), with no staging folder left; no traceback and no rosout error in the node
logs; the run's exit status as the README documents it (3 when the run or a node was
stopped by a signal; 0 for the controller once the plant has finished, since the run stops
it anyway), and its output names the cause.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tether_hil.bag import read_bag
from tether_hil.rig.recorder_config import staging_dir
from tether_hil.rig.supervisor import Supervisor, followers

pytestmark = pytest.mark.slow

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
MODULES = {'plant': 'tether_sim.node', 'controller': 'tether_controller.node',
           'recorder': 'tether_hil.rig.recorder'}
SIGNALS = {'SIGINT': (signal.SIGINT,), 'SIGINT twice': (signal.SIGINT, signal.SIGINT),
           'SIGTERM': (signal.SIGTERM,), 'SIGHUP': (signal.SIGHUP,)}
TARGETS = ('run', 'group', 'plant', 'controller', 'recorder')
PHASES = ('start-up', 'running', 'stopping')
CELLS = [(s, t, p) for s in SIGNALS for t in TARGETS for p in PHASES
         if not (t == 'plant' and p == 'stopping')]
RUNNING_BYTES = 30_000  # the new bag has this much: the loop runs
SECOND_SIGNAL_S = 0.2  # the second SIGINT lands while the first one's stop is under way
POLL_S = 0.02
PHASE_TIMEOUT_S = 90.0
RUN_TIMEOUT_S = 120.0
RUN_GRACE_S = 90.0  # the run stops its nodes (up to 15 s each) and drains the bag


@pytest.fixture(scope='module')
def old_bag(tmp_path_factory) -> Path:
    """A finalised bag of 0.1 orbit from ``tether-hil simulate``: the bag being replaced."""
    path = tmp_path_factory.mktemp('old') / 'bag'
    subprocess.run([sys.executable, '-m', 'tether_hil.cli', 'simulate', '--params-file',
                    str(CONFIG), '--orbits', '0.1', '--bag', str(path)], check=True,
                   capture_output=True, timeout=RUN_TIMEOUT_S)
    return path


def node_pids(run_pid: int) -> dict[str, int]:
    """Role -> pid of the run's node processes (running ``-m MODULE``)."""
    roles = {module: role for role, module in MODULES.items()}
    return {roles[argv[argv.index('-m') + 1]]: pid
            for pid, argv in followers(run_pid).items()
            if '-m' in argv and argv[argv.index('-m') + 1] in roles}


def wait_for(condition, what: str, run) -> object:
    deadline = time.monotonic() + PHASE_TIMEOUT_S
    while time.monotonic() < deadline:
        result = condition()
        if result:
            return result
        if not run.running():
            pytest.fail(f'the run ended before {what}:\n{run.output()}')
        time.sleep(POLL_S)
    pytest.fail(f'timed out after {PHASE_TIMEOUT_S:g} s waiting for {what}:\n{run.output()}')


def reach_phase(run, target: str, phase: str, bag_dir: Path) -> None:
    """Return once the run is in ``phase`` (for a node target: that node exists)."""
    if phase == 'start-up':
        role = 'recorder' if target in ('run', 'group') else target  # the first one started
        wait_for(lambda: role in node_pids(run.pid), f'the {role} process', run)
    elif phase == 'running':
        staged = staging_dir(bag_dir)  # where the new bag grows, beside the old one
        wait_for(lambda: sum(p.stat().st_size for p in staged.glob('*.mcap')) > RUNNING_BYTES,
                 'the loop to run', run)
    else:
        plant = wait_for(lambda: node_pids(run.pid).get('plant'), 'the plant', run)
        wait_for(lambda: not Path(f'/proc/{plant}').exists() or _zombie(plant),
                 'the plant to finish', run)


def _zombie(pid: int) -> bool:
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z'
    except OSError:
        return True


def send(run, target: str, signum: int) -> None:
    try:
        if target == 'run':
            os.kill(run.pid, signum)
        elif target == 'group':
            os.killpg(run.pid, signum)  # the run leads its own session and group
        else:
            pid = node_pids(run.pid).get(target)
            if pid is not None:  # a stopping run may have ended the node already
                os.kill(pid, signum)
    except ProcessLookupError:
        pass


@pytest.mark.parametrize('signals, target, phase', CELLS,
                         ids=[f'{s}-{t}-{p}' for s, t, p in CELLS])
def test_signal_leaves_a_bag_and_no_orphan(tmp_path, old_bag, folder_digest, signals, target,
                                           phase):
    bag_dir = tmp_path / 'bag'
    shutil.copytree(old_bag, bag_dir)
    old = folder_digest(bag_dir)
    orbits = '0.5' if phase == 'stopping' else '20'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', [sys.executable, '-m', 'tether_hil.cli', 'run',
                                       '--params-file', str(CONFIG), '--orbits', orbits,
                                       '--bag', str(bag_dir), '--overwrite', '--no-plot'])
        reach_phase(run, target, phase, bag_dir)
        for k, signum in enumerate(SIGNALS[signals]):
            if k:
                time.sleep(SECOND_SIGNAL_S)
            send(run, target, signum)
        code = run.wait(RUN_TIMEOUT_S)
        left = followers(run.pid)
    output = run.output()
    assert not left, f'processes left by the run: {left}\n{output}'

    expected = 0 if (target, phase) == ('controller', 'stopping') else 3
    assert code == expected, output
    if target in ('run', 'group'):
        assert 'interrupted' in output, output
    elif expected:
        name = signal.Signals(SIGNALS[signals][0]).name
        assert f'{target} exited early with status 0' in output, output
        assert f'stopping: {name} received' in output, output

    assert not staging_dir(bag_dir).parent.exists()
    if folder_digest(bag_dir) != old:  # else the old bag is intact
        recorded = read_bag(bag_dir)  # finalised: the seeking reader opens it
        assert recorded.parameters['tether_recorder']['bag_path'] == str(bag_dir)
    for log in bag_dir.with_name('bag.logs').glob('*.log'):
        text = log.read_text(errors='replace')
        assert 'Traceback' not in text, f'{log.name}:\n{text}'
        assert 'Failed to publish log message to rosout' not in text, f'{log.name}:\n{text}'
