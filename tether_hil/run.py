"""``tether-hil run``: plant, controller and recorder as separate processes, like a launch file.

The run is checked before anything starts (the same loaders as the nodes), then the three
nodes start with one params file on an isolated ROS domain: the recorder, the controller,
then the plant, which holds its first state until both have subscribed and exits after the
requested number of steps. The recorder is stopped last with SIGINT, which finalises the bag,
once the bag has stopped growing (it has written what it received).
If a node dies, hangs or the user presses Ctrl-C, the others are stopped the same way and
the run says which node failed and why. A node stopped by a signal (SIGSTOP, Ctrl-Z in
its terminal, a debugger) shows in /proc; a controller that runs but does not answer, as
the plant's lockstep fail-safe (a state unanswered for ``lockstep_timeout``, which the
plant logs); a hung recorder, or a loop that stands still, as a bag that stops growing for
``STALL_S`` (a plant that deadlocks while the controller still publishes its diagnostics
is caught only by the overall deadline).

Each run draws a fresh ``pairing_token`` (:func:`tether_rig.pairing.new_token`) for the
plant and the controller, so the plant obeys only this run's controller; the commands it
refused as foreign (its ``foreign_commands``) and those the bag recorded unsealed fail the
run with ``EXIT_FOREIGN``.
"""
from __future__ import annotations

import datetime
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

from tether_hil import rosenv
from tether_rig import pairing

NODES = (  # name, module; started in this order, stopped in reverse
    ('recorder', 'tether_hil.recorder'),
    ('controller', 'tether_controller.node'),
    ('plant', 'tether_sim.node'),
)
STOP_TIMEOUT_S = 15.0  # SIGINT -> SIGKILL
DRAIN_QUIET_S = 1.2  # the bag still for this long: the recorder has caught up
DRAIN_MAX_S = 60.0
STALL_S = 30.0  # no new bag bytes for this long: the loop hangs
UNANSWERED_MARK = '(lockstep_timeout)'  # in the plant's fail-safe warning
STOPPED_STATES = ('T', 't')  # /proc/PID/stat: stopped by a signal, or by a tracer
POLL_S = 0.2
STARTUP_GRACE_S = 60.0  # discovery and the law's derivation before the first step
MIN_LOCKSTEP_RATE = 200.0  # [steps/s] for the deadline; measured rates are ~1,000-2,000
EXIT_FOREIGN = 4  # the run received commands from a publisher other than its controller


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    log_path: Path

    def tail(self, lines: int = 12) -> str:
        try:
            text = self.log_path.read_text(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join(text[-lines:])


@dataclass
class RunOutcome:
    ok: bool
    reason: str
    wall_s: float
    exit_codes: dict = field(default_factory=dict)


def default_bag_dir(root: Path = Path('bags') / 'runs') -> Path:
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    return root / f'run_{stamp}'


def node_args(name: str, params_file: Path, bag_dir: Path, steps: int, mode: Optional[str],
              time_scale: Optional[float], overwrite: bool) -> list[str]:
    args = ['--ros-args', '--params-file', str(params_file)]
    if name == 'plant':
        args += ['-p', f'stop_after_steps:={steps}', '-p', 'wait_for_subscribers:=2']
        if mode is not None:
            args += ['-p', f'mode:={mode}']
        if time_scale is not None:
            args += ['-p', f'time_scale:={time_scale!r}']
    else:
        args += ['-p', 'use_sim_time:=true']
    if name == 'recorder':
        args += ['-p', f'bag_path:={bag_dir}', '-p', f'overwrite:={str(overwrite).lower()}']
    return args


def bag_bytes(bag_dir: Path) -> int:
    return sum(p.stat().st_size for p in bag_dir.glob('*.mcap')) if bag_dir.is_dir() else 0


def process_state(pid: int) -> str:
    """The state letter of /proc/PID/stat (R, S, D, T, t, Z, ...); '' if unreadable."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return ''


def drain(bag_dir: Path) -> None:
    """Wait until the recorder has written what it has received: the bag stops growing for
    ``DRAIN_QUIET_S`` (it flushes every 0.5 s), at most ``DRAIN_MAX_S``."""
    size, since, start = bag_bytes(bag_dir), time.monotonic(), time.monotonic()
    while time.monotonic() - since < DRAIN_QUIET_S and time.monotonic() - start < DRAIN_MAX_S:
        time.sleep(POLL_S)
        if bag_bytes(bag_dir) != size:
            size, since = bag_bytes(bag_dir), time.monotonic()


def stop(procs: Sequence[Proc]) -> dict:
    """SIGINT each process still running (in the given order), then SIGKILL after a deadline."""
    return {p.name: rosenv.stop_process(p.popen, STOP_TIMEOUT_S) for p in procs}


def execute(params_file: Path, bag_dir: Path, steps: int, expected_wall_s: float,
            log_dir: Path, mode: Optional[str] = None, time_scale: Optional[float] = None,
            overwrite: bool = False, progress=None) -> RunOutcome:
    """Start the three nodes, wait for the plant to finish ``steps``, stop everything."""
    env = rosenv.isolated_env()
    log_dir.mkdir(parents=True, exist_ok=True)
    procs: list[Proc] = []
    token = pairing.new_token()
    start = time.monotonic()
    reason, ok = '', False
    try:
        for name, module in NODES:
            log_path = log_dir / f'{name}.log'
            with open(log_path, 'wb') as log:
                popen = subprocess.Popen(
                    [sys.executable, '-m', module] + node_args(
                        name, params_file, bag_dir, steps, mode, time_scale, overwrite)
                    + ([] if name == 'recorder' else ['-p', f'pairing_token:={token}']),
                    env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                    start_new_session=True)  # Ctrl-C reaches us, and we stop them in order
            procs.append(Proc(name, popen, log_path))
        deadline = start + STARTUP_GRACE_S + expected_wall_s
        last_size, last_growth = -1, time.monotonic()
        while True:
            time.sleep(POLL_S)
            plant = procs[-1]
            code = plant.popen.poll()
            if code is not None:
                ok = code == 0
                reason = 'plant finished' if ok else \
                    f'plant exited with status {code}:\n{plant.tail()}'
                break
            died = [p for p in procs[:-1] if p.popen.poll() is not None]
            if died:
                p = died[0]
                reason = f'{p.name} exited early with status {p.popen.returncode}:\n{p.tail()}'
                break
            frozen = [p for p in procs if process_state(p.popen.pid) in STOPPED_STATES]
            if frozen:
                p = frozen[0]
                reason = (f'{p.name} is stopped (SIGSTOP, Ctrl-Z or a debugger): the loop '
                          f'cannot go on.\n{p.name} log:\n{p.tail(3)}')
                break
            controller = procs[1]
            if UNANSWERED_MARK in plant.tail():
                reason = (f'{controller.name} does not answer (running, but no command for '
                          f'the plant\'s lockstep_timeout):\nplant log:\n{plant.tail(3)}')
                break
            now = time.monotonic()
            size = bag_bytes(bag_dir)
            if size != last_size:
                last_size, last_growth = size, now
            elif now - last_growth > STALL_S and now - start > STARTUP_GRACE_S:
                reason = (f'no progress for {STALL_S:g} s (the bag stopped growing): a node '
                          f'hangs.\nplant log:\n{plant.tail()}')
                break
            if now > deadline:
                reason = f'the run did not finish within {deadline - start:.0f} s'
                break
            if progress is not None:
                progress(now - start, expected_wall_s)
    except KeyboardInterrupt:
        reason = 'interrupted (Ctrl-C)'
    finally:
        codes = stop(list(reversed(procs[1:])))  # plant, controller: nothing new to record
        if procs:
            drain(bag_dir)  # before the recorder's SIGINT, which drops what it has not read
        codes |= stop(procs[:1])
    return RunOutcome(ok, reason, time.monotonic() - start, codes)


def exit_status(finished: bool, checks_passed: bool, foreign_commands: int) -> int:
    """The run's exit status: 3 when a node died or hung (``finished`` false),
    ``EXIT_FOREIGN`` (4) when it received foreign commands, 1 when a check failed, else 0."""
    if not finished:
        return 3
    if foreign_commands:
        return EXIT_FOREIGN
    return 0 if checks_passed else 1


def last_status(bag_messages, node_name: str) -> dict[str, str]:
    """The values of ``node_name``'s last /diagnostics status in the bag."""
    from tether_rig import messages

    found: dict[str, str] = {}
    for m in bag_messages:
        if m.topic.lstrip('/') == messages.DIAGNOSTICS_TOPIC.lstrip('/'):
            for name, _, message, values in messages.diagnostics_values(
                    messages.deserialize(m.data, messages.DIAGNOSTICS_TOPIC)):
                if name == node_name:
                    found = dict(values, message=message)
    return found


def report(bag_dir: Path, outcome: RunOutcome) -> dict:
    """Summary (as ``simulate``), loop statistics and replay checks of a finished run, and
    the bag read (``recorded``), for a plot."""
    from tether_hil.bag import read_bag
    from tether_hil.replay import check_run, configs, run_from_messages, trajectory
    from tether_hil.simulate import summarize
    from tether_sim.params import CONTROLLER_NODE, PLANT_NODE

    b = read_bag(bag_dir)
    rec = run_from_messages(b.parameters, ((m.topic, m.data) for m in b.messages))
    _, law = configs(rec)
    loop = {'wall_s': outcome.wall_s, 'resent_states': rec.resent_states,
            'repeated_commands': rec.repeated_commands,
            'recorded_foreign_commands': rec.foreign_commands}
    loop |= {f'plant.{k}': v for k, v in last_status(b.messages, PLANT_NODE).items()}
    loop |= {f'controller.{k}': v
             for k, v in last_status(b.messages, CONTROLLER_NODE).items()}
    loop['foreign_commands'] = max(rec.foreign_commands,
                                   int(loop.get('plant.foreign_commands', 0)))
    return {'summary': summarize(trajectory(rec, law), law), 'loop': loop,
            'checks': check_run(rec), 'recorded': b}
