"""``./dev``, the wrapper the documented commands (``./dev run``, ``./dev tether-hil``) go
through: it passes on its program's exit status, also when a signal stops both."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

DEV = Path(__file__).resolve().parents[2] / 'dev'
TIMEOUT_S = 30.0
# A program that stops on SIGTERM with its own status, as tether-hil run does (3).
PROGRAM = ('import signal, sys, time\n'
           'signal.signal(signal.SIGTERM, lambda *_: sys.exit(3))\n'
           'print("up", flush=True)\n'
           'time.sleep(60)\n')


def test_a_process_group_sigterm_exits_with_the_programs_status(tmp_path):
    """A supervisor's SIGTERM to the group reaches ./dev and its program: ./dev waits for
    the program and exits with its status (it used to die first, 143, the program's status
    lost and its ROS_LOG_DIR left behind)."""
    out = tmp_path / 'out'
    with open(out, 'w') as stdout:
        dev = subprocess.Popen([str(DEV), 'python', '-c', PROGRAM], stdout=stdout,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        while 'up' not in out.read_text():
            assert time.monotonic() < deadline and dev.poll() is None, out.read_text()
            time.sleep(0.02)
        os.killpg(dev.pid, signal.SIGTERM)
        assert dev.wait(TIMEOUT_S) == 3
    finally:
        if dev.poll() is None:
            os.killpg(dev.pid, signal.SIGKILL)
            dev.wait(TIMEOUT_S)
