"""The signal matrix (issue 24): a stop or kill at any moment never costs a bag, never leaves
a process behind and never prints a traceback.

Cells: every program of a run (the ``tether-hil run`` tool, the plant, the controller, the
recorder) x {SIGINT, SIGTERM, SIGKILL} x {0.1 s, 0.5 s, 1 s, 3 s after that process
started, mid-run, finalisation} x {a new bag, ``--overwrite`` of an old bag}; and, to the run
and its process group, SIGINT twice and SIGHUP at 0.5 s, mid-run and finalisation with
``--overwrite``. The moments:

* 0.1 s .. 3 s: after the target process appeared (a node is still importing then: a
  supervised node starts with the stop signals blocked until its runtime handles them; the
  run is still checking its input at 0.1 s);
* mid-run: the new bag has grown past ``RUNNING_BYTES``;
* finalisation: the plant has made its last step and exited, the run is draining and
  stopping the others (the plant itself is gone: no cell).

Each cell is one short lockstep run (``ORBITS``), and ``PARALLEL`` cells run at once, each
on a ROS domain of its own (``tether-hil run`` reserves one). Each cell checks: no process
that follows the run (``TETHER_HIL_PARENT_PID``) is left; no traceback in the run's output
or the node logs; the exit status is one the README documents for that event; with a new
bag, a finalised bag (the seeking reader opens it) or none when no recorder was started
(the run was still checking its input), and after a SIGKILL of the recorder a cut bag that
``bag recover`` rewrites (or refuses: killed before its first message); with
``--overwrite``, the old bag byte for byte or a finalised new one that holds at least one
state, never an empty one.
"""
from __future__ import annotations

import concurrent.futures
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tether_hil.bag import read_bag
from tether_hil.rig.recorder_config import staging_dir, writes_into
from tether_hil.rig.supervisor import Supervisor, followers
from tether_rig.errors import DamagedBagError

pytestmark = pytest.mark.slow

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
TOOL = Path(sys.executable).parent / 'tether-hil'  # the console script, as a user starts it
MODULES = {'plant': 'tether_sim.node', 'controller': 'tether_controller.node',
           'recorder': 'tether_hil.rig.recorder'}
PROGRAMS = ('run', 'plant', 'controller', 'recorder')
SIGNALS = {'SIGINT': (signal.SIGINT,), 'SIGTERM': (signal.SIGTERM,),
           'SIGKILL': (signal.SIGKILL,), 'SIGINT twice': (signal.SIGINT, signal.SIGINT),
           'SIGHUP': (signal.SIGHUP,)}
MOMENTS = {'0.1 s': 0.1, '0.5 s': 0.5, '1 s': 1.0, '3 s': 3.0, 'mid-run': None,
           'finalisation': None}
BAGS = ('new', 'overwrite')
CELLS = [(p, s, m, b) for p in PROGRAMS for s in ('SIGINT', 'SIGTERM', 'SIGKILL')
         for m in MOMENTS for b in BAGS if not (p == 'plant' and m == 'finalisation')] + [
    (p, s, m, 'overwrite') for p in ('run', 'group') for s in ('SIGINT twice', 'SIGHUP')
    for m in ('0.5 s', 'mid-run', 'finalisation')]
ORBITS = '1'  # ~1,100 lockstep steps: a second or two of loop
PARALLEL = 2
RUNNING_BYTES = 30_000  # the new bag has this much: the loop runs
SECOND_SIGNAL_S = 0.2  # the second SIGINT lands while the first one's stop is under way
POLL_S = 0.01
PHASE_TIMEOUT_S = 90.0
RUN_TIMEOUT_S = 180.0
RUN_GRACE_S = 90.0  # the run stops its nodes (up to 15 s each) and drains the bag
LEAK_TIMEOUT_S = 30.0  # nodes whose run was killed stop by themselves (PR_SET_PDEATHSIG)
STOPPED_BY_A_NODE = {0, 3}  # 3: NODE exited early; 0: it had finished when stopped
FINISHED = 'run: plant finished'  # the run's line when the plant made all its steps


@pytest.fixture(scope='module')
def old_bag(tmp_path_factory) -> Path:
    """A finalised bag of 0.1 orbit from ``tether-hil simulate``: the bag being replaced."""
    path = tmp_path_factory.mktemp('old') / 'bag'
    subprocess.run([sys.executable, '-m', 'tether_hil.cli', 'simulate', '--params-file',
                    str(CONFIG), '--orbits', '0.1', '--bag', str(path)], check=True,
                   capture_output=True, timeout=RUN_TIMEOUT_S)
    return path


def node_pid(run_pid: int, role: str):
    for pid, argv in followers(run_pid).items():
        if '-m' in argv and argv[argv.index('-m') + 1] == MODULES[role]:
            return pid
    return None


def _zombie_or_gone(pid: int) -> bool:
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z'
    except OSError:
        return True


def wait_for(condition, run):
    """``condition()`` once true, or None when the run ended first (or after the timeout)."""
    deadline = time.monotonic() + PHASE_TIMEOUT_S
    while time.monotonic() < deadline and run.running():
        found = condition()
        if found:
            return found
        time.sleep(POLL_S)
    return None


def reach(run, program: str, moment: str, bag_dir: Path, overwrite: bool, started: float):
    """Wait for ``moment``; the PID to signal (None: the run ended before it)."""
    target = program in ('run', 'group')
    delay = MOMENTS[moment]
    if delay is not None:
        if target:
            time.sleep(max(0.0, started + delay - time.monotonic()))
            return run.pid if run.running() else None
        pid = wait_for(lambda: node_pid(run.pid, program), run)
        if pid is not None:
            time.sleep(delay)  # polled every POLL_S: the process is that young
        return pid
    if moment == 'mid-run':
        growing = writes_into(bag_dir, overwrite)  # made before the run: staged if there
        if not wait_for(lambda: sum(p.stat().st_size for p in growing.glob('*.mcap'))
                        > RUNNING_BYTES, run):
            return None
    else:  # finalisation: the plant has finished
        plant = wait_for(lambda: node_pid(run.pid, 'plant'), run)
        if plant is None or not wait_for(lambda: _zombie_or_gone(plant), run):
            return None
    return run.pid if target else node_pid(run.pid, program)


def send(program: str, pid: int, signums) -> None:
    for k, signum in enumerate(signums):
        if k:
            time.sleep(SECOND_SIGNAL_S)
        try:
            os.killpg(pid, signum) if program == 'group' else os.kill(pid, signum)
        except ProcessLookupError:
            pass  # ended meanwhile


def allowed_codes(program: str, signame: str, moment: str) -> set[int]:
    """The exit statuses the README documents for the event."""
    if program in ('run', 'group'):
        if signame == 'SIGKILL':
            return {-signal.SIGKILL}
        # 3: interrupted with nodes running; 128 + N: during its input checks or the report
        return {3} | {128 + s for s in SIGNALS[signame]}
    return STOPPED_BY_A_NODE if moment == 'finalisation' else {3}


def run_cell(base: Path, old_bag: Path, digest, program: str, signame: str, moment: str,
             bags: str) -> list[str]:
    """One cell; what went wrong (empty: nothing)."""
    cell = base / '-'.join(x.replace(' ', '_') for x in (program, signame, moment, bags))
    cell.mkdir(parents=True)
    bag_dir = cell / 'bag'
    old = None
    args = [str(TOOL), 'run', '--params-file', str(CONFIG),
            '--orbits', ORBITS, '--bag', str(bag_dir), '--no-plot']
    if bags == 'overwrite':
        shutil.copytree(old_bag, bag_dir)
        old = digest(bag_dir)
        args.append('--overwrite')
    with Supervisor(cell / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        started = time.monotonic()
        run = supervisor.start('run', args)
        pid = reach(run, program, moment, bag_dir, old is not None, started)
        if pid is not None:
            send(program, pid, SIGNALS[signame])
        code = run.wait(RUN_TIMEOUT_S)
        deadline = time.monotonic() + LEAK_TIMEOUT_S
        while followers(run.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = followers(run.pid)
    output = run.output()
    problems = []
    if left:
        problems.append(f'processes left: {left}')
    logs = bag_dir.with_name('bag.logs')
    for text in [output] + [p.read_text(errors='replace') for p in logs.glob('*.log')]:
        if 'Traceback' in text or 'Failed to publish log message to rosout' in text:
            problems.append(f'a traceback or a rosout error:\n{text[-3000:]}')
    allowed = allowed_codes(program, signame, moment)
    if program in MODULES and FINISHED in output:  # the signal came after the last step
        allowed = allowed | {0}  # (a fast machine ends a 1-orbit run within 3 s)
    if pid is not None and code not in allowed:
        problems.append(f'exit status {code}, not one of {sorted(allowed)}')
    recorder_killed = program == 'recorder' and signame == 'SIGKILL' and pid is not None
    problems += check_bag(bag_dir, old, digest, recorder_killed,
                          started_recorder=(logs / 'recorder.log').exists())
    return [f'{cell.name}: {p}\n--- run output ---\n{output[-2000:]}' for p in problems]


def check_bag(bag_dir: Path, old, digest, recorder_killed: bool,
              started_recorder: bool) -> list[str]:
    if old is not None:  # --overwrite: the old bag, or a new one with a state
        if digest(bag_dir) == old:
            if not recorder_killed and staging_dir(bag_dir).parent.exists():
                return [f'staging folder left: {list(staging_dir(bag_dir).parent.iterdir())}']
            return []
        try:
            states = read_bag(bag_dir).topics['/tether/state'].message_count
        except (DamagedBagError, KeyError, ValueError, OSError) as err:
            return [f'the old bag replaced by one that is not finalised or has no states: {err}']
        return [] if states else ['the old bag replaced by one without a state']
    if not (bag_dir / 'metadata.yaml').exists():
        return ['no bag, yet the recorder was started'] if started_recorder and \
            not recorder_killed else []
    try:
        read_bag(bag_dir)  # finalised: the seeking reader opens it
    except (DamagedBagError, ValueError) as err:
        if not recorder_killed:
            return [f'the bag is not finalised: {err}']
        recovered = subprocess.run([sys.executable, '-m', 'tether_hil.cli', 'bag', 'recover',
                                    str(bag_dir)], capture_output=True, text=True,
                                   timeout=RUN_TIMEOUT_S)
        if recovered.returncode != 0 and 'before it wrote any message' not in recovered.stderr:
            return [f'a cut bag that bag recover does not rewrite: {recovered.stderr}']
    return []


@pytest.mark.parametrize('program', PROGRAMS + ('group',))
def test_signal_matrix(tmp_path, old_bag, folder_digest, program):
    """The cells of ``program`` (module docstring), ``PARALLEL`` at a time; every problem
    reported."""
    cells = [c for c in CELLS if c[0] == program]
    start = time.monotonic()
    with concurrent.futures.ThreadPoolExecutor(PARALLEL) as pool:
        results = list(pool.map(lambda c: run_cell(tmp_path, old_bag, folder_digest, *c),
                                cells))
    problems = [p for cell in results for p in cell]
    print(f'{program}: {len(cells)} cells in {time.monotonic() - start:.0f} s')
    assert not problems, f'{len(problems)} problem(s):\n' + '\n\n'.join(problems)
