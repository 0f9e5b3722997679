"""``tether-hil run``: plant, controller and recorder as separate processes, like a launch file.

The run is checked before anything starts (the same loaders as the nodes), then the three
nodes start with the user's params file and the run's overrides (:func:`node_overrides`, a
node-scoped params file loaded after it, so they win) on an isolated ROS domain (or the one
given): the recorder, the controller,
then the plant, which holds its first state until both have subscribed and exits after the
requested number of steps. The recorder is stopped last with SIGINT, which finalises the bag,
once the bag has stopped growing (it has written what it received).
If a node dies, hangs or is stopped from outside, or the run gets SIGINT (Ctrl-C, also
twice), SIGTERM or SIGHUP, the others are stopped the same way and the run says which node
failed and why (:func:`tether_hil.rig.supervisor.exit_cause`: killed by signal N, disk full,
crashed with its last log line). The nodes run under a
:class:`tether_hil.rig.supervisor.Supervisor`, each in its own session, and follow this
process: if it is killed (SIGKILL), they stop by themselves and the recorder finalises the
bag, so no node is left on a domain that the next run may be given. A node stopped by a
signal (SIGSTOP, Ctrl-Z in its terminal, a debugger) shows in /proc; a controller that runs
but does not answer, as the plant's lockstep fail-safe (a state unanswered for
``lockstep_timeout``, which the plant logs); a hung recorder, or a loop that stands still,
as a bag whose last state does not advance for ``STALL_S`` (:class:`RecordedProgress`;
``STARTUP_GRACE_S`` for the first one). There is no deadline on the whole run: a slow
machine never fails a healthy run.

Each run draws a fresh ``pairing_token`` (:func:`tether_rig.pairing.new_token`) for the
plant and the controller, so the plant obeys only this run's controller; the commands it
refused as foreign (its ``foreign_commands``, read only from a ``/diagnostics`` status the
plant sealed: :func:`tether_hil.analysis.replay.diagnostics.rig_statuses`) and those the bag
recorded unsealed fail the run with ``EXIT_FOREIGN``. And so
does a second publisher on the command topic when the plant's ``command_seal`` is off (the
open bench: the graph counts them).

``controller`` ``external`` (``tether-hil run --controller external``): no controller is
started; the run waits for a controller brought to the rig (docs/contract.md) to pair, the
plant's first accepted command, and the plant's ``controller`` parameter records it.
"""
from __future__ import annotations

import datetime
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import yaml

from tether_hil.bag import follow
from tether_hil.bag.format import MCAP_MAGIC
from tether_hil.rig import ros_env
from tether_hil.rig.recorder_config import staging_dir, writes_into
from tether_hil.rig.supervisor import Child, Interrupted, Supervisor
from tether_rig import pairing
from tether_rig.errors import ConfigError
from tether_rig.process import interrupted
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE, ROS_PARAMETERS, VIEW_NODE
from tether_rig.sections import GLOBAL_TOPICS, fully_qualified

NODES = (  # name, module; started in this order, stopped in reverse
    ('recorder', 'tether_hil.rig.recorder'),
    ('controller', 'tether_controller.node'),
    ('plant', 'tether_sim.node'),
)
VIEW = ('view', 'tether_hil.rig.view_node')  # with --view: started before the controller
IN_PROCESS = 'in-process'  # --recording: the recorder in the plant's process
RECORDINGS = {  # --recording -> the processes of a run, as NODES
    'node': NODES,
    IN_PROCESS: (('controller', 'tether_controller.node'), ('plant', 'tether_hil.rig.inprocess')),
}
STOP_TIMEOUT_S = 15.0  # SIGINT -> SIGKILL
DRAIN_QUIET_S = 1.2  # the bag still for this long: the recorder has caught up
DRAIN_STATES_S = 3.0  # the bag grows, but no new state this long: not the loop's messages
DRAIN_MAX_S = 60.0  # a recorder still catching up on the loop's states
STALL_S = 30.0  # the recorded simulation time stands still this long: the loop hangs
UNANSWERED_MARK = '(lockstep_timeout)'  # in the plant's fail-safe warning
FINISHED_MARK = 'steps (stop_after_steps)'  # in the plant's last line after its last step
PAIRED_MARK = 'first command accepted'  # in the plant's log: a controller drives it
STOPPED_STATES = ('T', 't')  # /proc/PID/stat: stopped by a signal, or by a tracer
POLL_S = 0.2
STARTUP_GRACE_S = 60.0  # discovery and the law's derivation before the first step
OVERRIDES_FILE = 'overrides.yaml'  # in the log folder
RunProgress = Callable[[float, Optional[int]], None]  # (wall_s, step or None)
PairProgress = Callable[[float], None]  # --controller external: wall_s waited so far
CONTROLLERS = ('rig', 'external')  # --controller: the rig's own, or one brought to the rig
PAIR_TIMEOUT_S = 60.0  # --controller external: how long to wait for its first command
EXIT_FOREIGN = 4  # the run received commands from a publisher other than its controller


@dataclass
class RunOutcome:
    ok: bool
    reason: str
    wall_s: float
    exit_codes: dict = field(default_factory=dict)
    unpaired: bool = False  # --controller external: no controller paired in time
    warnings: list[str] = field(default_factory=list)  # what the run did not do as planned


def default_bag_dir(root: Path = Path('bags') / 'runs') -> Path:
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    return root / f'run_{stamp}'


def node_parameters(name: str, bag_dir: Any, steps: Any, mode: Optional[Any] = None,
                    time_scale: Optional[Any] = None, overwrite: Any = False,
                    pairing_token: Optional[Any] = None, in_process: bool = False,
                    controller: Optional[Any] = None,
                    discard_partial: Any = False,
                    freeze_parameters: Optional[Any] = None) -> dict[str, Any]:
    """The parameters a run gives node ``name`` (``NODES``) on top of the params file: used
    by :func:`node_overrides` and by ``launch/tether_hil.launch.py`` (there the values are
    launch substitutions). ``in_process``: the recorder runs in the plant's process
    (:mod:`tether_hil.rig.inprocess`): the plant waits for the controller alone (else for the
    recorder by name too), and the recorder logs at the plant's simulation time, without
    ``/clock``. ``controller`` (``CONTROLLERS``): the plant records what drives it.
    ``freeze_parameters`` (None: the params file's): every node refuses run-time changes."""
    values: dict[str, Any] = {}
    if name == 'plant':  # the first state waits for the controller and the recorder, named:
        # others may make the count first, and the states are volatile
        values = {'stop_after_steps': steps, 'wait_for_subscribers': 1 if in_process else 2}
        if not in_process:
            values['wait_for_nodes'] = [RECORDER_NODE]
        if controller is not None:
            values['controller'] = controller
    else:
        values = {'use_sim_time': not (in_process and name == 'recorder')}
    # every node (the recorder and the view too, which only record them) shares the run's
    # clock: the controller runs on its own in realtime
    if mode is not None:
        values['mode'] = mode
    if time_scale is not None:
        values['time_scale'] = time_scale
    if freeze_parameters is not None:
        values['freeze_parameters'] = freeze_parameters
    if name == 'recorder':
        values |= {'bag_path': bag_dir, 'overwrite': overwrite,
                   'discard_partial': discard_partial}
    elif pairing_token is not None and name != 'view':
        values['pairing_token'] = pairing_token
    return values


NODE_NAMES = {'plant': PLANT_NODE, 'controller': CONTROLLER_NODE, 'recorder': RECORDER_NODE,
              'view': VIEW_NODE}


def run_nodes(view: bool = False, recording: str = 'node', controller: str = 'rig'
              ) -> tuple[tuple[str, str], ...]:
    """The processes a run starts, in order (``RECORDINGS[recording]``, with ``VIEW`` before
    the controller when ``view``; without the controller when it is ``external``)."""
    nodes = RECORDINGS[recording]
    if view:
        i = [name for name, _ in nodes].index('controller')
        nodes = nodes[:i] + (VIEW,) + nodes[i:]
    if controller == 'external':
        nodes = tuple(node for node in nodes if node[0] != 'controller')
    return nodes


def node_overrides(bag_dir: Path, steps: int, mode: Optional[str] = None,
                   time_scale: Optional[float] = None, overwrite: bool = False,
                   pairing_token: Optional[str] = None, recording: str = 'node',
                   controller: Optional[str] = None, discard_partial: bool = False,
                   freeze_parameters: bool = False) -> dict[str, dict[str, Any]]:
    """The parameters a run sets on each node (:func:`node_parameters`), by node name: they
    win over the user's file (``pairing_token`` too, for plant and controller, when given).

    ``-p name:=value`` would not: rclpy stores it under ``/**``, which a node's own section
    of the params file overrides. A node-scoped params file loaded after the user's does.
    """
    return {NODE_NAMES[name]: node_parameters(
        name, str(bag_dir), int(steps), mode, None if time_scale is None else float(time_scale),
        bool(overwrite), pairing_token, recording == IN_PROCESS, controller,
        bool(discard_partial), True if freeze_parameters else None)
        for name, _ in run_nodes(view=True)}


def write_overrides(path: Path, overrides: Mapping[str, Mapping[str, Any]],
                    namespace: str = '/') -> Path:
    """Write ``overrides`` (:func:`node_overrides`) as a params file with a section per
    node, named by the node's fully qualified name in ``namespace``."""
    path.write_text(yaml.safe_dump({fully_qualified(node, namespace): {
        ROS_PARAMETERS: dict(values)} for node, values in overrides.items()}, sort_keys=True))
    return path


def namespace_args(namespace: str) -> list[str]:
    """The ROS arguments that put a node in ``namespace`` with the rig's clock and
    diagnostics in it too (``/sat1/clock``: each rig keeps its clock to itself); none for
    the root namespace."""
    if namespace == '/':
        return []
    return ['-r', f'__ns:={namespace}'] + [
        arg for topic in GLOBAL_TOPICS for arg in ('-r', f'{topic}:={topic.lstrip("/")}')]


def node_args(params_file: Path, overrides_file: Path, namespace: str = '/') -> list[str]:
    """The ROS arguments of every node of a run: the user's params file, then the run's
    overrides (:func:`write_overrides`), which rcl applies last, so they win; the
    namespace's (:func:`namespace_args`)."""
    return ['--ros-args', *namespace_args(namespace), '--params-file', str(params_file),
            '--params-file', str(overrides_file)]


class RecordedProgress:
    """How far a run has got: the last state in its growing bag, reading only what is new.

    The recorder closes an MCAP chunk every 0.5 s; each poll parses the complete top-level
    records appended since the last one (a partial record at the end waits for the next).
    """

    def __init__(self, bag_dir: Path, period_s: float, namespace: str = '/') -> None:
        self.bag_dir = bag_dir
        self.namespace = namespace
        self.period_ns = round(period_s * 1e9)
        self.step: Optional[int] = None  # of the last recorded state
        self._offset = len(MCAP_MAGIC)
        self._state_channels: set[int] = set()
        self._file: Optional[tuple[int, int]] = None  # (device, inode) being read
        # A file already there, unchanged since, is not this run's: the partial bag of a
        # killed recorder in the staging folder, which the new recorder deletes.
        self._stale = {self._signature(p) for p in bag_dir.glob('*.mcap')}

    @staticmethod
    def _signature(path: Path) -> tuple[int, int, int, int]:
        st = path.stat()
        return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns

    def poll(self) -> Optional[int]:
        """The step of the last state recorded so far (None before the first)."""
        files = sorted(self.bag_dir.glob('*.mcap'))
        try:
            if not files or self._signature(files[0]) in self._stale:
                return self.step
            f = open(files[0], 'rb')
        except FileNotFoundError:  # swapped in, or deleted, in between
            return self.step
        with f:
            st = os.fstat(f.fileno())
            if (st.st_dev, st.st_ino) != self._file or st.st_size < self._offset:
                self._file = st.st_dev, st.st_ino  # a new file: read it from its start
                self._offset, self._state_channels, self.step = len(MCAP_MAGIC), set(), None
            for _, self._offset, records in follow.scan(f, self._offset, st.st_size):
                self._records(records)
        return self.step

    def _records(self, records: list) -> None:
        from mcap.records import Channel

        from tether_rig import messages

        last = None
        for record in records:
            if isinstance(record, Channel) and \
                    record.topic == fully_qualified(messages.STATE_TOPIC, self.namespace):
                self._state_channels.add(record.id)
            elif getattr(record, 'channel_id', None) in self._state_channels:
                last = record.data
        if last is not None:
            stamp_ns, _, _ = messages.msg_to_state(messages.deserialize(
                last, messages.STATE_TOPIC))
            self.step = stamp_ns // self.period_ns


def run_progress(steps: int, steps_per_orbit: float, stream=None) -> RunProgress:
    """The run's progress line (:func:`tether_hil.present.progress.progress_line`, on the
    wall clock of the polls): step, orbits and ETA, redrawn on a terminal, a line every
    10 s off one."""
    from tether_hil.present.progress import progress_line

    wall = [0.0]
    line = progress_line('run', 'steps', stream, clock=lambda: wall[0], detail=lambda k: (
        f'{k / steps_per_orbit:.2f}/{steps / steps_per_orbit:.2f} orbits'))

    def show(wall_s: float, step: Optional[int]) -> None:
        wall[0] = wall_s
        if step is not None:  # None: no state yet
            line(step, steps)
    return show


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


def drain(bag_dir: Path, recorded: 'RecordedProgress') -> Optional[str]:
    """Wait until the recorder has written what it has received: the bag stops growing for
    ``DRAIN_QUIET_S`` (it flushes every 0.5 s). Bounded: a bag that keeps growing without a
    new state for ``DRAIN_STATES_S`` (a publisher other than the loop's nodes, which are
    stopped, keeps publishing), or for ``DRAIN_MAX_S`` in all, ends the wait; then the
    warning that says so, else None."""
    size, step = bag_bytes(bag_dir), recorded.poll()
    start = since = stepped = time.monotonic()
    while True:
        now = time.monotonic()
        if now - since >= DRAIN_QUIET_S:
            return None
        if now - stepped >= DRAIN_STATES_S or now - start >= DRAIN_MAX_S:
            return (f'the bag was still growing {now - start:.1f} s after the loop stopped, '
                    f'without a new state for {now - stepped:.1f} s (a publisher other than '
                    'the rig\'s nodes?): stopped the recorder without waiting for it')
        time.sleep(POLL_S)
        if bag_bytes(bag_dir) != size:
            size, since = bag_bytes(bag_dir), time.monotonic()
        if recorded.poll() != step:
            step, stepped = recorded.step, time.monotonic()


def check_log_dir(log_dir: Path) -> None:
    """ConfigError unless the node logs can go to ``log_dir`` (a folder, or nothing yet)."""
    if log_dir.exists() and not log_dir.is_dir():
        raise ConfigError(f'the node logs go to {log_dir}, which exists and is not a folder: '
                          'move it away or choose another --bag')


def execute(params_file: Path, bag_dir: Path, steps: int, step_s: float,
            log_dir: Path, mode: Optional[str] = None, time_scale: Optional[float] = None,
            overwrite: bool = False, progress: Optional[RunProgress] = None,
            domain_id: Optional[int] = None, stall_s: float = STALL_S,
            view: bool = False, recording: str = 'node', controller: str = 'rig',
            pairing_token: Optional[str] = None, pair_timeout_s: float = PAIR_TIMEOUT_S,
            pair_progress: Optional[PairProgress] = None, discard_partial: bool = False,
            namespace: str = '/', freeze_parameters: bool = False) -> RunOutcome:
    """Start the three nodes (four with ``view``: :data:`VIEW`), wait for the plant to
    finish ``steps`` of ``step_s`` [s of simulation time: the control period, or
    1 / plant_rate], stop everything.

    ``recording`` (``RECORDINGS``): ``node``, the recorder in a process of its own;
    ``in-process``, in the plant's (:mod:`tether_hil.rig.inprocess`), which finalises the bag
    itself when it stops.

    The overrides (:func:`node_overrides`) are written to ``log_dir/overrides.yaml``;
    ``progress(wall_s, step)`` is called on each poll (step None before the first state);
    ``domain_id`` replaces the isolated ROS_DOMAIN_ID; no new state for ``stall_s`` [s]
    (``STARTUP_GRACE_S`` before the first) stops the run as hung.

    ``namespace``: every node runs in it, with the rig's clock and diagnostics
    (:func:`namespace_args`).

    ``controller`` ``external``: no controller is started; the run waits up to
    ``pair_timeout_s`` for the plant's first accepted command (``pair_progress(wall_s)`` on
    each poll meanwhile), else it stops with ``unpaired``. ``pairing_token``: the run's
    token (default: a fresh one). ``freeze_parameters``: every node refuses run-time
    parameter changes.

    Every way out (the plant's end, a node's failure, an exception, SIGINT, SIGTERM or
    SIGHUP to this process, once or repeatedly) stops the plant and the controller, lets a
    recorder process drain, then stops it, which finalises the bag.
    """
    env = ros_env.isolated_env()
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    check_log_dir(log_dir)
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(f'cannot create {log_dir} for the node logs ({err.strerror})') \
            from None
    # (the plant records what drives it)
    overrides = write_overrides(log_dir / OVERRIDES_FILE, node_overrides(
        bag_dir, steps, mode, time_scale, overwrite, pairing_token or pairing.new_token(),
        recording, controller, discard_partial, freeze_parameters), namespace)
    recorded = RecordedProgress(writes_into(bag_dir, overwrite), step_s, namespace)
    start = time.monotonic()
    reason, ok, unpaired = '', False, False
    pairing_wait = None if controller != 'external' else (pair_timeout_s, pair_progress)
    warnings: list[str] = []
    with Supervisor(log_dir, env, STOP_TIMEOUT_S) as sup, sup.catch_stop_signals():
        try:
            for name, module in run_nodes(view, recording, controller):
                sup.start(name, [sys.executable, '-m', module] + node_args(
                    params_file, overrides, namespace), node=True)
            ok, reason = watch(sup.children, recorded, start, stall_s, progress, pairing_wait)
            unpaired = not ok and reason.startswith(UNPAIRED)
        except Interrupted as stop:
            reason = interrupted(stop.signum)
        finally:
            with sup.stopping():
                recorder = [p for p in sup.children if p.name == 'recorder']
                codes = sup.stop([p for p in reversed(sup.children) if p.name != 'recorder'])
                if recorder:  # plant and controller stopped: the recorder has all there is
                    late = drain(bag_dir, recorded)  # before the recorder's SIGINT, which
                    warnings += [late] if late else []  # drops what is unread
                    if ok and recorder[0].exited() is not None:  # stopped from outside
                        ok, reason = False, died(recorder[0])
                codes |= sup.stop(recorder)
    if not reason.startswith('interrupted') and sup.signals:
        ok, reason = False, interrupted(sup.signals[0])  # during the final stop
    return RunOutcome(ok, reason, time.monotonic() - start, codes, unpaired, warnings)


def bag_identity(bag_dir: Path) -> Optional[tuple[int, int]]:
    """(device, inode) of the bag folder, None if there is none: a recorder that replaces
    the bag (``overwrite``) swaps in another folder, so the same identity after a run means
    the old bag was kept."""
    try:
        st = bag_dir.stat()
    except OSError:
        return None
    return st.st_dev, st.st_ino


def died(child: Child) -> str:
    """Why ``child`` ended before the run stopped it, with the end of its log."""
    return (f'{child.name} exited early with status {child.exited()}: {child.cause()}\n'
            f'{child.tail()}')


UNPAIRED = 'no controller paired'  # the reason of a run whose external controller never came


def watch(procs: Sequence[Child], recorded: 'RecordedProgress', start: float, stall_s: float,
          progress: Optional[RunProgress],
          pairing_wait: Optional[tuple[float, Optional[PairProgress]]] = None
          ) -> tuple[bool, str]:
    """Poll the nodes until the plant ends, a node fails or the loop hangs: (ok, reason).
    ``pairing_wait`` (timeout [s], progress): first wait for the plant's first accepted
    command (an external controller), the stall clock standing meanwhile."""
    plant = next(p for p in procs if p.name == 'plant')
    last_step, last_growth = None, time.monotonic()
    while pairing_wait is not None:
        time.sleep(POLL_S)
        timeout, pair_progress = pairing_wait
        waited = time.monotonic() - start
        if PAIRED_MARK in plant.output():
            last_growth = time.monotonic()
            break
        if plant.exited() is not None:
            return False, died(plant)
        if waited > timeout:
            return False, (f'{UNPAIRED} within {timeout:g} s (--pair-timeout): no tension '
                           f'command the plant accepted')
        if pair_progress is not None:
            pair_progress(waited)
    while True:
        time.sleep(POLL_S)
        code = plant.exited()
        if code is not None:  # 0 after its last step, or 0 when a signal stopped it early
            finished = code == 0 and FINISHED_MARK in plant.output()
            return finished, 'plant finished' if finished else died(plant)
        for p in procs:
            if p is not plant and p.exited() is not None:
                return False, died(p)
        frozen = [p for p in procs if process_state(p.pid) in STOPPED_STATES]
        if frozen:
            p = frozen[0]
            return False, (f'{p.name} is stopped (SIGSTOP, Ctrl-Z or a debugger): the loop '
                           f'cannot go on.\n{p.name} log:\n{p.tail(3)}')
        if UNANSWERED_MARK in plant.tail():
            return False, (f'controller does not answer (running, but no command for '
                           f'the plant\'s lockstep_timeout):\nplant log:\n{plant.tail(3)}')
        now, step = time.monotonic(), recorded.poll()
        if step != last_step:
            last_step, last_growth = step, now
        elif now - last_growth > (stall_s if step is not None else STARTUP_GRACE_S):
            return False, (f'no progress for {now - last_growth:.0f} s (no new state recorded'
                           f'{"" if step is None else f" after step {step}"}): a node hangs.'
                           f'\nplant log:\n{plant.tail()}')
        if progress is not None:
            progress(now - start, step)


def exit_status(finished: bool, checks_passed: bool, foreign_commands: int) -> int:
    """The run's exit status: 3 when a node died or hung (``finished`` false),
    ``EXIT_FOREIGN`` (4) when it received foreign commands, 1 when a check failed, else 0."""
    if not finished:
        return 3
    if foreign_commands:
        return EXIT_FOREIGN
    return 0 if checks_passed else 1


def foreign_traffic(rec: Any) -> dict[str, Any]:
    """What other nodes put on the rig's state topics and ``/clock`` (each fails the run with
    ``EXIT_FOREIGN``): ``foreign_states``, the unsealed states the bag holds or the
    controller's sealed count of those it ignored, whichever is more (``recorded_foreign_states``:
    per topic), and ``foreign_clock_publishers``, the most the plant saw on its /clock at
    once besides its own (its sealed status)."""
    def count(node: str, key: str) -> int:
        value = rec.statuses.get(node, {}).get(key)
        return value if isinstance(value, int) and not isinstance(value, bool) \
            and value > 0 else 0
    return {'foreign_states': max(sum(rec.foreign_states.values()),
                                  count(CONTROLLER_NODE, 'foreign_states')),
            'recorded_foreign_states': dict(rec.foreign_states),
            'foreign_clock_publishers': count(PLANT_NODE, 'foreign_clock_publishers')}


def report(bag_dir: Path, outcome: RunOutcome) -> dict:
    """Summary (as ``simulate``), loop statistics and replay checks of a finished run, and
    the bag read (``recorded``), for a plot."""
    from tether_hil.analysis.replay.checks import check_run
    from tether_hil.analysis.replay.record import configs, run_from_bag, trajectory
    from tether_hil.bag import read_bag
    from tether_hil.offline.metrics import summarize

    b = read_bag(bag_dir)
    rec = run_from_bag(b)
    if not len(rec.state_stamps_ns):  # a run stopped before its first step
        raise ConfigError(f'{bag_dir}: the bag holds no states')
    _, law = configs(rec)
    loop = {'wall_s': outcome.wall_s, 'resent_states': rec.resent_states,
            'repeated_commands': rec.repeated_commands,
            'recorded_foreign_commands': rec.foreign_commands,
            'foreign_statuses': rec.foreign_statuses}
    for prefix, node in (('plant', PLANT_NODE), ('controller', CONTROLLER_NODE)):
        loop |= {f'{prefix}.{k}': v for k, v in rec.statuses.get(node, {}).items()}
    loop['foreign_commands'] = max(rec.foreign_commands, rec.plant_refusals or 0)
    loop |= foreign_traffic(rec)
    # the open bench has no seal to tell a second controller by: the graph does
    loop['extra_command_publishers'] = max(0, int(loop.get('plant.command_publishers', 0))
                                           - 1) if rec.seal_off else 0
    loop['controller'] = 'external' if rec.external else 'rig'
    summary = summarize(trajectory(rec, law), law)
    if rec.external and not rec.law_declared:  # the reference law's figures are not its
        summary |= {'law': 'external', 'lambda': None, 'predicted_decay_per_orbit': None}
    return {'summary': summary, 'loop': loop,
            'checks': check_run(rec), 'recorded': b}
