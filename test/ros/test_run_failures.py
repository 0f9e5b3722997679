"""tether-hil run when things go wrong: a node dies, hangs, or the user presses Ctrl-C.

Each time the run must stop, say which node failed and why, exit 3, and leave a readable
bag. The run's node processes are found among the children of the ``tether-hil run``
process (each in its own session, so a signal to the run reaches only the run).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tether_hil.bag import read_bag
from tether_hil.rig.supervisor import stop_process

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
ORBITS = 50  # ~50 s in lockstep: long enough to fail in the middle
TIMEOUT_S = 120.0
STOP_GRACE_S = 90.0  # the run stops its three nodes (up to 15 s each) and drains the bag


def children(pid: int) -> dict[str, int]:
    """Node module -> pid of the processes whose parent is ``pid``."""
    found = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / 'stat').read_text().rsplit(')', 1)[1].split()[1])
            argv = (entry / 'cmdline').read_bytes().split(b'\0')
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        if ppid == pid and b'-m' in argv:
            found[argv[argv.index(b'-m') + 1].decode()] = int(entry.name)
    return found


def start_run(bag_dir: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file',
                             str(CONFIG), '--orbits', str(ORBITS), '--bag', str(bag_dir),
                             '--no-plot'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def wait_running(run: subprocess.Popen, bag_dir: Path) -> dict[str, int]:
    """The node pids, once the loop has written some data."""
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        mcap = list(bag_dir.glob('*.mcap'))
        nodes = children(run.pid)
        if len(nodes) == 3 and mcap and mcap[0].stat().st_size > 100_000:
            return nodes
        assert run.poll() is None, run.communicate()
        time.sleep(0.1)
    pytest.fail(f'the run did not get going within {TIMEOUT_S} s')


def finish(run: subprocess.Popen) -> tuple[int, str]:
    try:
        out, err = run.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f'tether-hil run still running {TIMEOUT_S} s after the fault')
    return run.returncode, out + err


@pytest.mark.parametrize('fault, node, says', [
    (signal.SIGKILL, 'tether_controller.node', 'controller exited early with status -9'),
    (signal.SIGSTOP, 'tether_controller.node', 'controller is stopped'),
    (signal.SIGSTOP, 'tether_sim.node', 'plant is stopped'),
    (signal.SIGINT, None, 'interrupted (Ctrl-C)'),
], ids=['kill controller', 'stop controller', 'stop plant', 'ctrl-c'])
def test_the_run_stops_says_why_and_leaves_a_bag(tmp_path, fault, node, says):
    bag_dir = tmp_path / 'run'
    run, target = start_run(bag_dir), None
    try:
        nodes = wait_running(run, bag_dir)
        target = run.pid if node is None else nodes[node]
        os.kill(target, fault)
        code, output = finish(run)
    finally:
        # SIGINT, never SIGKILL, so that the run stops the nodes it started (SIGKILL after
        # the grace); a stopped node gets SIGKILL from the run, and here in case the run
        # failed to: it never reacts to SIGINT.
        stop_process(run, STOP_GRACE_S)
        if fault == signal.SIGSTOP and target is not None:
            try:
                os.kill(target, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert code == 3, output
    assert says in output
    assert not [pid for pid in nodes.values() if Path(f'/proc/{pid}').exists()]  # all ended
    recorded = read_bag(bag_dir)  # finalised: the seeking reader opens it
    counts = {name: t.message_count for name, t in recorded.topics.items()}
    assert counts['/tether/state'] > 100, counts
