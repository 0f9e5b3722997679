"""The node runtime on the recorder (the node with the most to lose): start-up, stop
signals, a parent that forwards them, a parent that dies, a bag path it cannot write.

The recorder runs without the other rig nodes (it records nothing; its parameter fetch
times out, which is not under test). Each test checks the bag it leaves and the log.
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
from tether_hil.rig.supervisor import Supervisor
from tether_rig.process import KEPT_MARK, PARENT_PID_ENV

REFERENCE_BAG = Path(__file__).resolve().parents[2] / 'bags' / 'linear'
RECORDER = [sys.executable, '-m', 'tether_hil.rig.recorder', '--ros-args']
START_TIMEOUT_S = 30.0
EXIT_TIMEOUT_S = 30.0
UP = 'recording into'
# A parent that passes a SIGINT on to its child, as ros2 launch does: with a process-group
# SIGINT the child gets two.
FORWARDER = ('import signal, subprocess, sys\n'
             'child = subprocess.Popen(sys.argv[1:])\n'
             'signal.signal(signal.SIGINT, lambda *_: child.send_signal(signal.SIGINT))\n'
             'sys.exit(child.wait())\n')
# A parent that asks its child to follow it, then waits to be killed.
FOLLOWED = ('import os, subprocess, sys, time\n'
            f'os.environ["{PARENT_PID_ENV}"] = str(os.getpid())\n'
            'child = subprocess.Popen(sys.argv[1:])\n'
            'print(child.pid, flush=True)\n'
            'time.sleep(600)\n')


@pytest.fixture
def supervisor(tmp_path):
    with Supervisor(tmp_path / 'logs', grace_s=EXIT_TIMEOUT_S) as sup:
        yield sup


@pytest.fixture
def old_bag(tmp_path, folder_digest) -> tuple[Path, str]:
    """A copy of a committed bag at ``tmp_path/bag`` and its digest."""
    path = tmp_path / 'bag'
    shutil.copytree(REFERENCE_BAG, path)
    return path, folder_digest(path)


def wait_log(child, text: str, timeout: float = START_TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout
    while text not in child.output():
        if time.monotonic() > deadline or not child.running():
            pytest.fail(f'no "{text}" from {child.name}:\n{child.output()}')
        time.sleep(0.02)


def assert_clean(child) -> None:
    out = child.output()
    assert 'Traceback' not in out, out
    assert 'Failed to publish log message to rosout' not in out, out


def assert_new_bag(path: Path) -> None:
    recorded = read_bag(path)  # finalised: the seeking reader opens it
    assert recorded.parameters['tether_recorder']['bag_path'] == str(path)
    assert not staging_dir(path).parent.exists()


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_overwrite_keeps_the_old_bag_unless_the_new_one_holds_a_state(
        supervisor, old_bag, folder_digest, signum):
    """Alone, the recorder records no state: the old bag stays, byte for byte, and the log
    says so (it was replaced by an empty bag whose check said "holds no states")."""
    path, old = old_bag
    recorder = supervisor.start('recorder', RECORDER + [
        '-p', f'bag_path:={path}', '-p', 'overwrite:=true'], node=True)
    wait_log(recorder, UP)
    assert str(staging_dir(path)) in recorder.output()
    assert folder_digest(path) == old  # recording: the old bag untouched
    recorder.popen.send_signal(signum)
    assert recorder.wait(EXIT_TIMEOUT_S) == 0, recorder.output()
    assert folder_digest(path) == old
    assert not staging_dir(path).parent.exists()
    assert f'{KEPT_MARK}{path}: the new one holds no state' in recorder.output()
    assert_clean(recorder)


def test_a_partial_bag_is_not_deleted_unless_told(supervisor, old_bag, folder_digest):
    path, old = old_bag
    shutil.copytree(REFERENCE_BAG, staging_dir(path))  # a killed recorder's, maybe recovered
    partial = folder_digest(staging_dir(path))
    recorder = supervisor.start('recorder', RECORDER + [
        '-p', f'bag_path:={path}', '-p', 'overwrite:=true'], node=True)
    assert recorder.wait(EXIT_TIMEOUT_S) == 2, recorder.output()
    assert 'discard_partial:=true deletes it' in recorder.output()
    assert folder_digest(staging_dir(path)) == partial and folder_digest(path) == old
    recorder = supervisor.start('recorder', RECORDER + [
        '-p', f'bag_path:={path}', '-p', 'overwrite:=true', '-p', 'discard_partial:=true'],
        node=True)
    wait_log(recorder, UP)
    recorder.popen.send_signal(signal.SIGINT)
    assert recorder.wait(EXIT_TIMEOUT_S) == 0, recorder.output()
    assert not staging_dir(path).parent.exists() and folder_digest(path) == old


@pytest.mark.parametrize('delay_s', [0.0, 0.2, 0.5, 1.0, 1.5, 2.5])
def test_a_sigint_at_any_moment_of_start_up_leaves_the_old_or_a_final_bag(
        supervisor, old_bag, folder_digest, delay_s):
    path, old = old_bag
    recorder = supervisor.start('recorder', RECORDER + [
        '-p', f'bag_path:={path}', '-p', 'overwrite:=true'], node=True)
    time.sleep(delay_s)
    recorder.popen.send_signal(signal.SIGINT)
    assert recorder.wait(EXIT_TIMEOUT_S) == 0, recorder.output()
    if folder_digest(path) != old:
        assert_new_bag(path)
    assert not staging_dir(path).parent.exists()
    assert not list(path.parent.glob('*.mcap'))
    assert_clean(recorder)


def test_repeated_signals_do_not_interrupt_the_finalisation(supervisor, tmp_path):
    path = tmp_path / 'bag'
    recorder = supervisor.start('recorder', RECORDER + ['-p', f'bag_path:={path}'], node=True)
    wait_log(recorder, UP)
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        recorder.popen.send_signal(signum)
        time.sleep(0.01)
    assert recorder.wait(EXIT_TIMEOUT_S) == 0, recorder.output()
    assert_new_bag(path)
    assert 'stopping: SIGINT received' in recorder.output()
    assert_clean(recorder)


def test_a_process_group_sigint_finalises_and_exits_0(supervisor, tmp_path):
    path = tmp_path / 'bag'
    parent = supervisor.start('forwarder', [sys.executable, '-c', FORWARDER] + RECORDER + [
        '-p', f'bag_path:={path}'])
    wait_log(parent, UP)
    os.killpg(parent.pid, signal.SIGINT)  # the forwarder leads the group: both get it
    assert parent.wait(EXIT_TIMEOUT_S) == 0, parent.output()
    assert_new_bag(path)
    assert_clean(parent)


def test_a_node_whose_parent_dies_stops_cleanly(supervisor, tmp_path):
    path = tmp_path / 'bag'
    parent = supervisor.start('followed', [sys.executable, '-c', FOLLOWED] + RECORDER + [
        '-p', f'bag_path:={path}'])
    wait_log(parent, UP)
    pid = int(parent.output().split()[0])
    parent.popen.kill()  # SIGKILL: nothing can be forwarded
    parent.popen.wait(timeout=EXIT_TIMEOUT_S)
    deadline = time.monotonic() + EXIT_TIMEOUT_S
    while Path(f'/proc/{pid}').exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not Path(f'/proc/{pid}').exists(), parent.output()
    assert_new_bag(path)
    assert 'stopping: SIGTERM received' in parent.output() \
        or 'is gone' in parent.output(), parent.output()
    assert_clean(parent)


def test_a_plain_run_does_not_follow_its_parent(tmp_path):
    """Without the variable (``ros2 run``, a shell) nothing is watched: the node outlives a
    parent that is killed."""
    path = tmp_path / 'bag'
    log = tmp_path / 'recorder.log'
    script = FOLLOWED.replace(f'os.environ["{PARENT_PID_ENV}"] = str(os.getpid())\n', '')
    with log.open('w') as out:
        parent = subprocess.Popen([sys.executable, '-c', script] + RECORDER + [
            '-p', f'bag_path:={path}'], stdout=out, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)
    pid = None
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while UP not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)
        pid = int(log.read_text().split()[0])
        parent.kill()
        parent.wait(timeout=EXIT_TIMEOUT_S)
        time.sleep(1.0)  # the watch would have stopped it within 0.1 s
        assert Path(f'/proc/{pid}').exists(), log.read_text()
    finally:
        if pid is not None and Path(f'/proc/{pid}').exists():
            os.kill(pid, signal.SIGINT)  # ours: started by this test's child
            deadline = time.monotonic() + EXIT_TIMEOUT_S
            while Path(f'/proc/{pid}').exists() and time.monotonic() < deadline:
                time.sleep(0.05)
    assert_new_bag(path)


@pytest.mark.parametrize('where', ['under a file', 'existing bag'])
def test_a_bag_path_it_cannot_write_exits_2_at_start_up(supervisor, tmp_path, where,
                                                        old_bag, folder_digest):
    path, old = old_bag
    if where == 'under a file':
        (tmp_path / 'file').write_text('')
        path = tmp_path / 'file' / 'bag'
    recorder = supervisor.start('recorder', RECORDER + ['-p', f'bag_path:={path}'], node=True)
    assert recorder.wait(EXIT_TIMEOUT_S) == 2, recorder.output()
    errors = [line for line in recorder.output().splitlines() if line.strip()]
    assert len(errors) == 1 and 'bag_path' in errors[0] and '[ERROR]' in errors[0], errors
    if where == 'existing bag':
        assert folder_digest(path) == old
    assert not list(tmp_path.glob('.*.partial'))


CRASHING = '''
from rclpy.node import Node
from tether_rig.runtime import run_node


class Crashing(Node):
    def __init__(self):
        super().__init__('crashing')
        self.create_timer(0.05, self.fail)

    def fail(self):
        raise {error}


run_node(Crashing, 'crashing')
'''


@pytest.mark.parametrize('error, last, cause, status', [
    ("KeyError('boom')", "crashed: KeyError: 'boom'", 'crashed with status 3: ', 3),
    ("OSError(27, 'File too large')", 'disk full: [Errno 27] File too large',
     'disk full (EFBIG/ENOSPC): [Errno 27] File too large', 5),
], ids=['exception', 'disk full'])
def test_a_crash_exits_3_with_one_last_line_naming_it(supervisor, error, last, cause, status):
    node = supervisor.start('crashing', [sys.executable, '-c', CRASHING.format(error=error)],
                            node=True)
    assert node.wait(EXIT_TIMEOUT_S) == status, node.output()
    assert 'Traceback' in node.output()  # for the developer; the last line for the user
    assert node.output().splitlines()[-1].endswith(last), node.output()
    assert cause in node.cause()
