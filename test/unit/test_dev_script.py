"""``./dev``, the wrapper the documented commands (``./dev run``, ``./dev tether-hil``) go
through: it passes on its program's exit status, also when a signal stops both."""
from __future__ import annotations

import os
import re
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


def fake_root(tmp_path: Path) -> Path:
    """A copy of ./dev beside a fake .venv whose python chatters on stdout as pip does on
    a first install, and whose tether-hil prints one JSON object."""
    root = tmp_path / 'clone'
    (root / '.venv' / 'bin').mkdir(parents=True)
    # what ./dev hashes (its package_sources: folders, and files with a suffix) exists
    sources = re.search(r'package_sources=\(([^)]*)\)', DEV.read_text()).group(1).split()
    for name in sources:
        (root / name).mkdir() if '.' not in name else (root / name).write_text('')
    (root / 'requirements.txt').write_text('')
    (root / 'dev').write_bytes(DEV.read_bytes())
    programs = {'python': 'case "$1" in -V) echo "Python 3.0";; *) echo "Collecting numpy";; '
                          'esac',
                'tether-hil': 'echo \'{"ok": true}\''}
    for name, body in programs.items():
        (root / '.venv' / 'bin' / name).write_text(f'#!/bin/sh\n{body}\n')
    for path in [root / 'dev', *(root / '.venv' / 'bin').iterdir()]:
        path.chmod(0o755)
    return root


def test_first_use_installs_on_stderr_so_json_on_stdout_stays_valid(tmp_path):
    """pip's output on a fresh clone went to stdout, ahead of the results: ./dev tether-hil
    ... --json > r.json was not JSON."""
    import json

    root = fake_root(tmp_path)
    done = subprocess.run([str(root / 'dev'), 'tether-hil', '--json'], capture_output=True,
                          text=True, timeout=TIMEOUT_S, env=dict(os.environ, TMPDIR=str(tmp_path)))
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == {'ok': True}
    assert 'Collecting numpy' in done.stderr and 'installing requirements.txt' in done.stderr


def test_an_unknown_program_leaves_no_ros_log_folder(tmp_path):
    root = fake_root(tmp_path)
    tmp = tmp_path / 'tmp'
    tmp.mkdir()
    done = subprocess.run([str(root / 'dev'), 'foo'], capture_output=True, text=True,
                          timeout=TIMEOUT_S, env=dict(os.environ, TMPDIR=str(tmp)))
    assert done.returncode == 2 and 'no program foo' in done.stderr
    assert done.stdout == '' and list(tmp.iterdir()) == []
