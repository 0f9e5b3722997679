"""``tether-hil run``: plant, controller and recorder as separate processes, like a launch file.

The run is checked before anything starts (the same loaders as the nodes), then the three
nodes start with one params file on an isolated ROS domain: the recorder, the controller,
then the plant, which holds its first state until both have subscribed and exits after the
requested number of steps. The recorder is stopped last with SIGINT, which finalises the bag,
once the bag has stopped growing (it has written what it received).
If a node dies, hangs or is stopped from outside, or the run gets SIGINT (Ctrl-C, also
twice), SIGTERM or SIGHUP, the others are stopped the same way and the run says which node
failed and why (:func:`tether_hil.supervisor.exit_cause`: killed by signal N, disk full,
crashed with its last log line). The nodes run under a
:class:`tether_hil.supervisor.Supervisor`, each in its own session, and follow this
process: if it is killed (SIGKILL), they stop by themselves and the recorder finalises the
bag, so no node is left on a domain that the next run may be given. A node stopped by a
signal (SIGSTOP, Ctrl-Z in its terminal, a debugger) shows in /proc; a controller that runs
but does not answer, as the plant's lockstep fail-safe (a state unanswered for
``lockstep_timeout``, which the plant logs); a hung recorder, or a loop that stands still,
as a bag that stops growing for ``STALL_S`` (a plant that deadlocks while the controller
still publishes its diagnostics is caught only by the overall deadline).
"""
from __future__ import annotations

import datetime
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

from tether_hil import rosenv
from tether_hil.recorder_params import staging_dir
from tether_hil.supervisor import Child, Interrupted, Supervisor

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
FINISHED_MARK = 'steps (stop_after_steps)'  # in the plant's last line after its last step
STOPPED_STATES = ('T', 't')  # /proc/PID/stat: stopped by a signal, or by a tracer
POLL_S = 0.2
STARTUP_GRACE_S = 60.0  # discovery and the law's derivation before the first step
MIN_LOCKSTEP_RATE = 200.0  # [steps/s] for the deadline; measured rates are ~1,000-2,000


@dataclass
class RunOutcome:
    ok: bool
    reason: str
    wall_s: float
    exit_codes: dict = field(default_factory=dict)


def default_bag_dir(root: Path = Path('bags') / 'runs') -> Path:
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    return root / f'run_{stamp}'


def node_parameters(name: str, bag_dir: Any, steps: Any, mode: Optional[Any] = None,
                    time_scale: Optional[Any] = None, overwrite: Any = False) -> dict[str, Any]:
    """The parameters a run gives node ``name`` on top of the params file: used by
    :func:`node_args` and by ``launch/tether_hil.launch.py`` (there the values are launch
    substitutions)."""
    if name == 'plant':  # the first state waits for the controller and the recorder
        values = {'stop_after_steps': steps, 'wait_for_subscribers': 2}
        if mode is not None:
            values['mode'] = mode
        if time_scale is not None:
            values['time_scale'] = time_scale
        return values
    values = {'use_sim_time': True}
    if name == 'recorder':
        values |= {'bag_path': bag_dir, 'overwrite': overwrite}
    return values


def ros_value(value: Any) -> str:
    """``value`` as the right-hand side of ``-p name:=value``."""
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, float) else str(value)


def node_args(name: str, params_file: Path, bag_dir: Path, steps: int, mode: Optional[str],
              time_scale: Optional[float], overwrite: bool) -> list[str]:
    args = ['--ros-args', '--params-file', str(params_file)]
    for key, value in node_parameters(name, bag_dir, steps, mode, time_scale,
                                      overwrite).items():
        args += ['-p', f'{key}:={ros_value(value)}']
    return args


def bag_bytes(bag_dir: Path) -> int:
    """Bytes of the bag being written: at ``bag_dir``, or in its staging folder while it
    replaces an existing bag (``--overwrite``)."""
    return sum(p.stat().st_size for d in (bag_dir, staging_dir(bag_dir)) if d.is_dir()
               for p in d.glob('*.mcap'))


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


def interrupted(signum: int) -> str:
    return 'interrupted (Ctrl-C)' if signum == signal.SIGINT else \
        f'interrupted ({signal.Signals(signum).name})'


def execute(params_file: Path, bag_dir: Path, steps: int, expected_wall_s: float,
            log_dir: Path, mode: Optional[str] = None, time_scale: Optional[float] = None,
            overwrite: bool = False, progress=None) -> RunOutcome:
    """Start the three nodes, wait for the plant to finish ``steps``, stop everything.

    Every way out (the plant's end, a node's failure, an exception, SIGINT, SIGTERM or
    SIGHUP to this process, once or repeatedly) stops the plant and the controller, lets the
    recorder drain, then stops it, which finalises the bag.
    """
    start = time.monotonic()
    reason, ok = '', False
    with Supervisor(log_dir, rosenv.isolated_env(), STOP_TIMEOUT_S) as sup, \
            sup.catch_stop_signals():
        try:
            for name, module in NODES:
                sup.start(name, [sys.executable, '-m', module] + node_args(
                    name, params_file, bag_dir, steps, mode, time_scale, overwrite), node=True)
            ok, reason = watch(sup.children, bag_dir, start, expected_wall_s, progress)
        except Interrupted as stop:
            reason = interrupted(stop.signum)
        finally:
            with sup.stopping():
                procs = sup.children
                codes = sup.stop(list(reversed(procs[1:])))  # plant, controller
                if procs:
                    drain(bag_dir)  # before the recorder's SIGINT, which drops what is unread
                    if ok and procs[0].exited() is not None:  # stopped from outside
                        ok, reason = False, died(procs[0])
                codes |= sup.stop(procs[:1])
    if not reason.startswith('interrupted') and sup.signals:
        ok, reason = False, interrupted(sup.signals[0])  # during the final stop
    return RunOutcome(ok, reason, time.monotonic() - start, codes)


def died(child: Child) -> str:
    """Why ``child`` ended before the run stopped it, with the end of its log."""
    return (f'{child.name} exited early with status {child.exited()}: {child.cause()}\n'
            f'{child.tail()}')


def watch(procs: Sequence[Child], bag_dir: Path, start: float, expected_wall_s: float,
          progress) -> tuple[bool, str]:
    """Poll the nodes until the plant ends, a node fails or the loop hangs: (ok, reason)."""
    recorder, controller, plant = procs
    deadline = start + STARTUP_GRACE_S + expected_wall_s
    last_size, last_growth = -1, time.monotonic()
    while True:
        time.sleep(POLL_S)
        code = plant.exited()
        if code is not None:  # 0 after its last step, or 0 when a signal stopped it early
            finished = code == 0 and FINISHED_MARK in plant.output()
            return finished, 'plant finished' if finished else died(plant)
        for p in (recorder, controller):
            if p.exited() is not None:
                return False, died(p)
        frozen = [p for p in procs if process_state(p.pid) in STOPPED_STATES]
        if frozen:
            p = frozen[0]
            return False, (f'{p.name} is stopped (SIGSTOP, Ctrl-Z or a debugger): the loop '
                           f'cannot go on.\n{p.name} log:\n{p.tail(3)}')
        if UNANSWERED_MARK in plant.tail():
            return False, (f'{controller.name} does not answer (running, but no command for '
                           f'the plant\'s lockstep_timeout):\nplant log:\n{plant.tail(3)}')
        now = time.monotonic()
        size = bag_bytes(bag_dir)
        if size != last_size:
            last_size, last_growth = size, now
        elif now - last_growth > STALL_S and now - start > STARTUP_GRACE_S:
            return False, (f'no progress for {STALL_S:g} s (the bag stopped growing): a node '
                           f'hangs.\nplant log:\n{plant.tail()}')
        if now > deadline:
            return False, f'the run did not finish within {deadline - start:.0f} s'
        if progress is not None:
            progress(now - start, expected_wall_s)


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
    if not len(rec.state_stamps_ns):  # a run stopped before its first step
        raise ValueError(f'{bag_dir}: the bag holds no states')
    _, law = configs(rec)
    loop = {'wall_s': outcome.wall_s, 'resent_states': rec.resent_states,
            'repeated_commands': rec.repeated_commands}
    loop |= {f'plant.{k}': v for k, v in last_status(b.messages, PLANT_NODE).items()}
    loop |= {f'controller.{k}': v
             for k, v in last_status(b.messages, CONTROLLER_NODE).items()}
    return {'summary': summarize(trajectory(rec, law), law), 'loop': loop,
            'checks': check_run(rec), 'recorded': b}
