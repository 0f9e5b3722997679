"""One run per ROS domain and namespace on this machine (``tether_hil.rig.domain_lock``)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tether_hil.rig import domain_lock
from tether_rig.errors import ConfigError

DEADLINE_S = 60.0  # a Python child's start-up on a loaded machine
HOLDER = ('import sys; from tether_hil.rig import domain_lock; '
          'domain_lock.hold(int(sys.argv[1]), sys.argv[2]); print("held", flush=True); '
          'sys.stdin.read()')


@pytest.fixture
def lock_dir(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv(domain_lock.LOCK_DIR_ENV, str(tmp_path / 'locks'))
    monkeypatch.setattr(domain_lock, '_held', {})
    return tmp_path / 'locks'


def holder(domain: int, namespace: str) -> subprocess.Popen:
    """Another process holding ``domain`` and ``namespace``, once it has said so."""
    child = subprocess.Popen([sys.executable, '-c', HOLDER, str(domain), namespace],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + DEADLINE_S
    line = child.stdout.readline()  # blocks until the child holds it or exits
    assert line == 'held\n' and time.monotonic() < deadline, child.communicate()
    return child


def test_a_held_domain_and_namespace_are_refused_naming_the_holder(lock_dir):
    child = holder(17, '/sat1')
    try:
        with pytest.raises(ConfigError) as err:
            domain_lock.hold(17, '/sat1')
        line = str(err.value)
        assert '\n' not in line
        assert line.startswith(f'ROS_DOMAIN_ID 17 with namespace /sat1 is held by another run '
                               f'on this machine (PID {child.pid}, lock ')
        domain_lock.hold(17, '/sat2')  # another namespace may share the domain
        domain_lock.hold(18, '/sat1')  # and another domain the namespace
    finally:
        child.kill()
        child.wait(DEADLINE_S)
    # the kernel dropped the dead holder's lock: the domain is free again
    assert domain_lock.hold(17, '/sat1') in domain_lock.held_fds()


def test_lock_files_name_domain_and_namespace(lock_dir):
    assert domain_lock.lock_path(5, '/').name == 'domain-5.lock'
    assert domain_lock.lock_path(5, '/sat1').name == 'domain-5-sat1.lock'
    assert domain_lock.lock_path(5, '/fleet/sat1').name == 'domain-5-fleet-sat1.lock'


def test_run_refuses_a_held_domain_before_any_node_starts(lock_dir, tmp_path):
    """``run --domain-id N --namespace NAME`` on a domain and namespace another run holds:
    one line naming them and the holder's PID, exit 2, no bag, no node log."""
    child = holder(23, '/sat1')
    try:
        done = subprocess.run(
            [sys.executable, '-m', 'tether_hil.cli', 'run', '--domain-id', '23', '--namespace',
             'sat1', '--orbits', '0.01', '--bag', str(tmp_path / 'bag'), '--no-plot'],
            capture_output=True, text=True, timeout=DEADLINE_S, env=os.environ)
    finally:
        child.send_signal(signal.SIGTERM)
        child.wait(DEADLINE_S)
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.splitlines()
    assert line.startswith('tether-hil: error: ROS_DOMAIN_ID 23 with namespace /sat1 is held '
                           f'by another run on this machine (PID {child.pid}'), line
    assert not (tmp_path / 'bag').exists() and not (tmp_path / 'bag.logs').exists()
