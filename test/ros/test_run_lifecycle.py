"""``tether-hil run`` when its recorder dies: exit 3 (a failed run, not bad input), the
cause named on the last line (killed by a signal, disk full), nothing left running; and
when the run itself is killed: its nodes stop by themselves and finalise the bag."""
from __future__ import annotations

import os
import shutil
import signal
import sys
import time
from pathlib import Path

from tether_hil.bag import read_bag
from tether_hil.rig.recorder_config import staging_dir
from tether_hil.rig.supervisor import Supervisor, followers

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
REFERENCE_BAG = Path(__file__).resolve().parents[2] / 'bags' / 'linear'
RUN_TIMEOUT_S = 120.0
RUN_GRACE_S = 90.0
FILE_LIMIT_BLOCKS = 300  # ulimit -f: 300 KiB, reached after ~2,000 steps


def run_args(bag_dir: Path, orbits: str = '20') -> list[str]:
    return [sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file', str(CONFIG),
            '--orbits', orbits, '--bag', str(bag_dir), '--no-plot']


def recorder_pid(run_pid: int) -> int:
    (pid,) = [pid for pid, argv in followers(run_pid).items() if 'tether_hil.rig.recorder' in argv]
    return pid


def last_line(output: str) -> str:
    return [line for line in output.splitlines() if line.strip()][-1]


def test_a_killed_run_leaves_no_node_and_a_finalised_bag(tmp_path, wait_running):
    bag_dir = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', run_args(bag_dir))
        wait_running(run, bag_dir, RUN_TIMEOUT_S)
        nodes = followers(run.pid)
        assert len(nodes) == 3
        run.popen.kill()
        assert run.wait(RUN_TIMEOUT_S) == -signal.SIGKILL
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while followers(run.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not followers(run.pid)  # on a domain the next run may be given
    recorded = read_bag(bag_dir)  # finalised: the seeking reader opens it
    assert recorded.topics['/tether/state'].message_count > 100
    for log in bag_dir.with_name('bag.logs').glob('*.log'):
        assert 'SIGTERM received' in log.read_text(), log.read_text()  # PR_SET_PDEATHSIG


def test_a_killed_recorder_fails_the_run_with_3_naming_the_signal(tmp_path, wait_running):
    bag_dir = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', run_args(bag_dir))
        wait_running(run, bag_dir, RUN_TIMEOUT_S)
        os.kill(recorder_pid(run.pid), signal.SIGKILL)
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    line = last_line(run.output())
    assert code == 3, run.output()
    assert line.startswith('tether-hil: failed: recorder exited early with status -9: '
                           'killed by signal 9 (SIGKILL)'), line
    assert 'tether-hil bag recover' in line


def test_a_full_disk_fails_the_run_with_3_naming_it(tmp_path):
    bag_dir = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', ['bash', '-c', f'ulimit -f {FILE_LIMIT_BLOCKS}; '
                                       'exec "$@"', 'bash'] + run_args(bag_dir))
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    line = last_line(run.output())
    assert code == 3, run.output()
    assert line.startswith('tether-hil: failed: recorder exited early with status 5: disk '
                           'full (EFBIG/ENOSPC): [Errno 27] File too large'), line


def test_an_overwrite_after_a_killed_recorder_follows_the_new_bag(tmp_path):
    """``run --overwrite`` where a killed recorder left its partial bag in the staging
    folder: the new recorder replaces it, and the run's progress and stall detector follow
    the new file from its start (they used to read it at the old file's offset: a
    MemoryError traceback, exit 1). The run ends as a healthy one and swaps its bag in."""
    bag_dir = tmp_path / 'bag'
    shutil.copytree(REFERENCE_BAG, bag_dir)
    staged = staging_dir(bag_dir)
    staged.mkdir(parents=True)
    (staged / 'metadata.yaml').write_bytes((REFERENCE_BAG / 'metadata.yaml').read_bytes())
    mcap = next(REFERENCE_BAG.glob('*.mcap')).read_bytes()
    (staged / 'bag_0.mcap').write_bytes(mcap[:len(mcap) // 20])  # cut mid-record
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', run_args(bag_dir, orbits='1')
                               + ['--overwrite', '--discard-partial'])
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    assert code == 0, run.output()
    assert 'Traceback' not in run.output(), run.output()
    assert read_bag(bag_dir).parameters['tether_plant']['stop_after_steps'] == 1086
    assert not staged.parent.exists()
