"""The process supervisor without ROS: sessions, stop on every way out, signals, causes."""
from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from tether_hil.rig.supervisor import Interrupted, Supervisor, exit_cause, followers
from tether_rig.process import PARENT_PID_ENV

SLEEPER = ['sleep', '60']  # dies of SIGINT (-2) at any moment
GRACE_S = 5.0
STATUS = [sys.executable, '-c', f'import os; print(open("/proc/self/status").read()); '
          f'print("follows", os.environ.get("{PARENT_PID_ENV}"), flush=True)']


def alive(pid: int) -> bool:
    return Path(f'/proc/{pid}').exists()


@pytest.mark.parametrize('code, log, cause', [
    (-9, '', 'killed by signal 9 (SIGKILL)'),
    (-signal.SIGXFSZ, '', 'file size limit exceeded, disk full'),
    (0, '[INFO] [1] [tether_plant]: stopping: SIGINT received\n',
     'exited cleanly ([INFO] [1] [tether_plant]: stopping: SIGINT received)'),
    (2, '[ERROR] [1] [tether_recorder]: invalid parameters: bag_path = 1\n',
     'refused its parameters: [ERROR] [1] [tether_recorder]: invalid parameters: bag_path = 1'),
    (3, 'Traceback\n  File x\nOSError: [Errno 28]\n[ERROR] [1] [r]: disk full: [Errno 28] No '
        'space left on device\n', 'disk full (EFBIG/ENOSPC): [Errno 28] No space left on device'),
    (3, '[ERROR] [1] [p]: crashed: KeyError: 1\nexit\n', 'crashed with status 3: [ERROR] [1] '
        '[p]: crashed: KeyError: 1'),
])
def test_exit_cause_names_it(code, log, cause):
    assert cause in exit_cause(code, log)


def test_children_are_stopped_when_the_block_raises(tmp_path):
    with pytest.raises(RuntimeError, match='boom'):
        with Supervisor(tmp_path, grace_s=GRACE_S) as sup:
            children = [sup.start('a', SLEEPER), sup.start('a', SLEEPER)]
            raise RuntimeError('boom')
    assert [c.popen.returncode for c in children] == [-signal.SIGINT] * 2
    assert not any(alive(c.pid) for c in children)
    assert sorted(p.name for p in tmp_path.glob('*.log')) == ['a-2.log', 'a.log']


def test_a_child_has_its_own_session(tmp_path):
    with Supervisor(tmp_path, grace_s=GRACE_S) as sup:
        child = sup.start('sleeper', SLEEPER)
        assert os.getsid(child.pid) == child.pid != os.getsid(0)


def test_a_node_child_follows_this_process_and_starts_with_stop_signals_blocked(tmp_path):
    with Supervisor(tmp_path, grace_s=GRACE_S) as sup:
        node = sup.start('node', STATUS, node=True)
        other = sup.start('other', STATUS)
        assert node.wait(GRACE_S) == other.wait(GRACE_S) == 0
    blocked = {name: int(line.split()[1], 16) for name, child in (('node', node),
               ('other', other)) for line in child.output().splitlines()
               if line.startswith('SigBlk:')}
    mask = sum(1 << (s - 1) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    assert blocked == {'node': mask, 'other': 0}
    assert f'follows {os.getpid()}' in node.output()
    assert 'follows None' in other.output()


def test_followers_are_the_running_node_children(tmp_path):
    with Supervisor(tmp_path, grace_s=GRACE_S) as sup:
        node = sup.start('node', SLEEPER, node=True)
        sup.start('other', SLEEPER)
        assert followers(os.getpid()) == {node.pid: SLEEPER}
    assert followers(os.getpid()) == {}


def test_a_stop_signal_interrupts_once_then_is_only_noted(tmp_path):
    with Supervisor(tmp_path, grace_s=GRACE_S) as sup, sup.catch_stop_signals():
        child = sup.start('sleeper', SLEEPER)
        with pytest.raises(Interrupted) as caught:
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs right after
        assert caught.value.signum == signal.SIGTERM
        os.kill(os.getpid(), signal.SIGINT)  # noted, not raised: the stop runs to its end
        os.kill(os.getpid(), signal.SIGHUP)
        assert sup.stop() == {'sleeper': -signal.SIGINT}
    assert sup.signals == [signal.SIGTERM, signal.SIGINT, signal.SIGHUP]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert not alive(child.pid)


# The two tests above in a process that inherited SIGINT ignored, as a shell starts a
# background job (./dev test &, nohup): without this suite's fixtures, which reset it.
IGNORED_SIGINT_SCENARIO = """
import json, os, signal, sys
from pathlib import Path
from tether_hil.rig.supervisor import Interrupted, Supervisor
inherited = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
try:
    with Supervisor(Path(sys.argv[1]), grace_s=5.0) as sup:
        children = [sup.start('a', ['sleep', '60']), sup.start('a', ['sleep', '60'])]
        raise RuntimeError('boom')
except RuntimeError:
    pass
raised = False
with Supervisor(Path(sys.argv[1]), grace_s=5.0) as sup, sup.catch_stop_signals():
    sup.start('sleeper', ['sleep', '60'])
    try:
        os.kill(os.getpid(), signal.SIGTERM)
    except Interrupted:
        raised = True
    stopped = sup.stop()
print(json.dumps({'inherited_ignored': inherited, 'block': [c.popen.returncode
                  for c in children], 'raised': raised, 'stopped': stopped,
                  'after': signal.getsignal(signal.SIGINT) is signal.default_int_handler}))
"""


def test_children_stop_on_sigint_when_the_supervisor_inherited_it_ignored(tmp_path):
    import json
    import subprocess

    out = subprocess.run([sys.executable, '-c', IGNORED_SIGINT_SCENARIO, str(tmp_path)],
                         capture_output=True, text=True, timeout=60, check=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert json.loads(out.stdout) == {
        'inherited_ignored': True, 'block': [-signal.SIGINT] * 2, 'raised': True,
        'stopped': {'sleeper': -signal.SIGINT}, 'after': True}


def test_a_signal_while_a_child_starts_is_raised_once_it_is_registered(tmp_path):
    with Supervisor(tmp_path, grace_s=GRACE_S) as sup, sup.catch_stop_signals():
        sup._starting = True  # as inside start(), between Popen and the registration
        os.kill(os.getpid(), signal.SIGINT)
        sup._starting = False
        with pytest.raises(Interrupted):
            sup.start('sleeper', SLEEPER)
        assert [c.name for c in sup.children] == ['sleeper']  # registered: it gets stopped
    assert not alive(sup.children[0].pid)


def test_the_domain_stays_reserved_while_a_child_outlives_the_run(tmp_path):
    """A run SIGKILLed mid-way: its nodes stop by themselves, and until the last has gone
    no other run can be given their ROS_DOMAIN_ID (the child holds the reservation)."""
    import socket
    import subprocess

    from domain_coordinator.impl import PORT_BASE

    script = ('import sys\nfrom pathlib import Path\nfrom tether_hil.rig import ros_env\n'
              'from tether_hil.rig.supervisor import Supervisor\n'
              'domain = ros_env.session_domain_id()\n'
              'child = Supervisor(Path(sys.argv[1])).start(\n'
              "    'node', [sys.executable, '-c', 'import time; time.sleep(120)'])\n"
              'print(domain, child.pid, flush=True)\n')
    out = subprocess.run([sys.executable, '-c', script, str(tmp_path)], capture_output=True,
                         text=True, timeout=60, check=True).stdout
    domain, pid = map(int, out.split())

    def free() -> bool:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind(('', PORT_BASE + domain))
            except OSError:
                return False
            return True
    try:
        assert not free()  # the run has exited; its child still holds the domain
    finally:
        os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 30.0
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert free()
