"""The rig's processes under measurement: lockstep loops, real-time periods, start-up.

The nodes start as ``tether-hil run`` starts them (:mod:`tether_hil.rig.run`): recorder, then
controller, then plant, each ``python -m MODULE --ros-args --params-file F`` with the same
overrides, on this process's isolated ROS domain. A :class:`Monitor` node in this process
listens to the plant's ``/diagnostics`` (1 Hz, off the loop's path) and, where a figure
needs it, taps ``tether/state`` or ``tether/tension_command``; the run figures come from
``tether-hil run``.

Timing sources, all in the system clock so they compare with the spawn time: the DDS
source timestamp of each message (stamped by the publisher at ``publish``; also the
publish time in the bag), the ROS log line stamps, the monitor's receive times.
CPU per step comes from /proc/PID/stat, sampled after the warm-up and at the end.
"""
from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np
import rclpy
import yaml
from common import (BENCH_DIR, NS_PER_S, BenchError, Child, cpu_seconds, descendants, rss_bytes,
                    start, stop_all)
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from tether_hil import bag
from tether_rig import messages
from tether_rig.names import (CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE, ROS_PARAMETERS,
                              SHARED_SECTION)
from tether_rig.params import CLOCK_PARAMS, read_params_file
from tether_sim.params import load_plant_config

SPIN_S = 0.02
POLL_S = 0.02
STARTUP_TIMEOUT_S = 60.0  # Python start-up (twice: the ROS wheels re-execute), derivation
STATE_TOPIC = '/' + messages.STATE_TOPIC
COMMAND_TOPIC = '/' + messages.COMMAND_TOPIC
LOG_STAMP = r'\[INFO\] \[(\d+\.\d+)\] \[{node}\]: {text}'
RSS_PERIOD_S = 5.0
PONG_EXIT_S = 5.0  # for pong to notice that ping has left (a SIGINT after that)
DRAIN_S = 1.0  # after the plant stops: time for its last diagnostics to arrive
WHATIF = str(BENCH_DIR / 'whatif.py')
MODULES = {'recorder': 'tether_hil.rig.recorder', 'controller': 'tether_controller.node',
           'plant': 'tether_sim.node'}
IN_PROCESS_MODULE = 'tether_hil.rig.inprocess'  # the plant with the recorder in its process


# --- the monitor node -------------------------------------------------------------------

@dataclass
class Tap:
    """Messages seen on one topic: stamp, source time and receive time [ns] of each."""

    stamps: list[int] = field(default_factory=list)
    source_ns: list[int] = field(default_factory=list)
    received_ns: list[int] = field(default_factory=list)


class Monitor:
    """A node in this process on its own rclpy context; spin it with :meth:`spin_until`."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node('bench_monitor', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.plant_diagnostics: list[tuple[float, dict[str, str]]] = []  # (monotonic, values)
        self._taps: dict[str, object] = {}
        self.node.create_subscription(DiagnosticArray, messages.DIAGNOSTICS_TOPIC,
                                      self._on_diagnostics, 100)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for name, _, _, values in messages.diagnostics_values(msg):
            if name == PLANT_NODE:
                self.plant_diagnostics.append((now, values))

    def tap(self, topic: str) -> Tap:
        """Record every message on ``topic`` (a JointState topic of the rig)."""
        tap = Tap()

        def record(msg: JointState, info: dict) -> None:
            tap.received_ns.append(time.time_ns())
            tap.stamps.append(messages.stamp_to_ns(msg.header.stamp))
            tap.source_ns.append(info['source_timestamp'])
        self._taps[topic] = self.node.create_subscription(JointState, topic, record,
                                                          messages.rig_qos(topic=topic))
        return tap

    def untap(self, topic: str) -> None:
        """Stop listening to ``topic``; what the tap recorded stays."""
        self.node.destroy_subscription(self._taps.pop(topic))

    def last_step(self) -> int:
        return int(self.plant_diagnostics[-1][1]['step']) if self.plant_diagnostics else -1

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str,
                   children: Sequence[Child] = (), idle: Callable[[], None] = lambda: None
                   ) -> None:
        """Spin until ``done()``; BenchError on timeout or when a child exits non-zero."""
        deadline = time.monotonic() + timeout
        while not done():
            check_children(children, what)
            if time.monotonic() > deadline:
                raise BenchError(f'timed out after {timeout:g} s waiting for {what}')
            self.executor.spin_once(timeout_sec=SPIN_S)
            idle()

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=SPIN_S)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def check_children(children: Sequence[Child], what: str) -> None:
    for c in children:
        code = c.exited()
        if code not in (None, 0):
            raise BenchError(f'{c.name} exited with status {code} while waiting for {what}:'
                             f'\n{c.tail()}')


def wait_children(done: Callable[[], bool], timeout: float, what: str,
                  children: Sequence[Child], idle: Callable[[], None] = lambda: None) -> None:
    """Poll (no ROS) until ``done()``; BenchError on timeout or a child's bad exit."""
    deadline = time.monotonic() + timeout
    while not done():
        check_children(children, what)
        if time.monotonic() > deadline:
            raise BenchError(f'timed out after {timeout:g} s waiting for {what}')
        time.sleep(POLL_S)
        idle()


# --- processes ------------------------------------------------------------------------

def node_args(name: str, params: Path, bag_dir: Optional[Path], extra: Sequence[str] = (),
              sim_time: bool = True) -> list[str]:
    """The overrides ``tether-hil run`` gives each node (:func:`tether_hil.rig.run.node_args`).

    ``sim_time=False`` is a what-if: controller and recorder on the wall clock, so neither
    takes ``/clock`` (the recorder still records it).
    """
    args = ['--ros-args', '--params-file', str(params)]
    if name != 'plant':
        args += ['-p', f'use_sim_time:={str(sim_time).lower()}']
    if name == 'recorder':
        args += ['-p', f'bag_path:={bag_dir}', '-p', 'overwrite:=false']
    return args + list(extra)


def plant_params(base: Path, work: Path, **plant: object) -> Path:
    """A copy of ``base`` with ``plant`` values in the ``tether_plant`` section, the rig's
    clock (``mode``, ``time_scale``) in ``/**``, which every node must share.

    A ``-p`` override loses against a node's own section of a params file (rcl applies
    ``/**`` values first, the node's section after), so a value that the file sets for a
    node can only be changed by a second file.
    """
    sections = read_params_file(base)
    clock = {k: v for k, v in plant.items() if k in CLOCK_PARAMS}
    sections[SHARED_SECTION] = {**sections.get(SHARED_SECTION, {}), **clock}
    sections[PLANT_NODE] = {**sections.get(PLANT_NODE, {}),
                            **{k: v for k, v in plant.items() if k not in clock}}
    work.mkdir(parents=True, exist_ok=True)
    path = work / 'params.yaml'
    path.write_text(yaml.safe_dump({name: {ROS_PARAMETERS: values}
                                    for name, values in sections.items()}, sort_keys=False))
    return path


def start_rig(params: Path, log_dir: Path, plant_extra: Sequence[str],
              bag_dir: Optional[Path], sim_time: bool = True, listeners: int = 0,
              events: bool = False, profile_dir: Optional[Path] = None, bare: bool = False,
              in_process: bool = False) -> list[Child]:
    """Recorder (when ``bag_dir``), controller, plant; in that order, as tether-hil run.

    ``in_process``: controller, then the plant with the recorder in its process
    (:mod:`tether_hil.rig.inprocess`, as ``tether-hil run --recording in-process``); the
    plant's ``-p`` values and the recorder's go in a second params file, each under its
    node (a ``-p`` would reach both nodes, and each refuses the other's names).

    The plant waits for the recorder and the controller, plus ``listeners`` more
    subscriptions to ``tether/state`` (the monitor's). ``events``, ``bare``: each node under
    bench/whatif.py with ``--events`` (rclpy's EventsExecutor), ``--bare`` (no QoS event
    handlers), what-ifs. ``profile_dir``: every node (what-if or not)
    under ``python -m cProfile -o profile_dir/NAME.prof`` (written when it exits).
    """
    names = (['recorder'] if bag_dir is not None and not in_process else []) \
        + ['controller', 'plant']
    plant = ['-p', f'wait_for_subscribers:={len(names) - 1 + listeners}', *plant_extra]
    modules = dict(MODULES)
    if in_process:
        if bag_dir is None:
            raise BenchError('in-process recording needs a bag folder')
        modules['plant'] = IN_PROCESS_MODULE
        log_dir.mkdir(parents=True, exist_ok=True)
        pairs = [plant[i + 1].split(':=', 1) for i in range(0, len(plant), 2)]
        if any(plant[i] != '-p' for i in range(0, len(plant), 2)):
            raise BenchError(f'in-process plant arguments must be -p pairs: {plant}')
        overrides = log_dir / 'in_process.yaml'
        overrides.write_text(yaml.safe_dump({
            PLANT_NODE: {ROS_PARAMETERS: {k: yaml.safe_load(v) for k, v in pairs}},
            RECORDER_NODE: {ROS_PARAMETERS: {'bag_path': str(bag_dir), 'overwrite': False,
                                             'use_sim_time': False}}}))
        plant = ['--params-file', str(overrides)]

    def runner(name: str) -> list[str]:
        profile = [] if profile_dir is None else \
            ['-m', 'cProfile', '-o', str(profile_dir / f'{name}.prof')]
        if events or bare:
            return profile + [WHATIF] + ['--events'] * events + ['--bare'] * bare
        return profile + ['-m']
    if profile_dir is not None:
        profile_dir.mkdir(parents=True, exist_ok=True)
    return [start(n, runner(n) + [modules[n]] + node_args(
        n, params, bag_dir, plant if n == 'plant' else (), sim_time), log_dir, node=True)
        for n in names]


def stop_rig(children: Sequence[Child]) -> None:
    """Stop in reverse start order (the recorder last: it finalises the bag on SIGINT)."""
    codes = stop_all(reversed(children))
    bad = {n: c for n, c in codes.items() if c not in (0, None)}
    if bad:
        by_name = {c.name: c for c in children}
        raise BenchError('; '.join(f'{n} exited with status {c}:\n{by_name[n].tail()}'
                                   for n, c in bad.items()))


def cpu_of(children: Sequence[Child]) -> dict[str, float]:
    out = {}
    for c in children:
        cpu = cpu_seconds(c.pid)
        if cpu is None:
            raise BenchError(f'{c.name}: no CPU time (reaped too early)')
        out[c.name] = cpu
    return out


def cpu_per_step(before: dict[str, float], after: dict[str, float], steps: int
                 ) -> dict[str, float]:
    return {name: 1e6 * (after[name] - before[name]) / steps for name in before}


# --- bags -----------------------------------------------------------------------------

def publish_times(bag_dir: Path, topic: str) -> np.ndarray:
    """Publish (DDS source) times [ns] of ``topic``'s messages, in log-time order."""
    path = next(bag_dir.glob('*.mcap'), None)
    if path is None:
        raise BenchError(f'{bag_dir}: no .mcap file: the recorder wrote no bag')
    with open(path, 'rb') as stream:
        times = [m.publish_time for _, _, m in
                 make_reader(stream).iter_messages(topics=[topic], log_time_order=True)]
    return np.asarray(times, dtype=np.int64)


def bag_size(bag_dir: Path) -> int:
    return sum(p.stat().st_size for p in bag_dir.glob('*.mcap'))


# --- loops ----------------------------------------------------------------------------

@dataclass
class LoopResult:
    """One lockstep loop: its rate after the warm-up and what it cost."""

    what: str
    steps_per_s: float
    steps: int
    wall_s: float
    period_us: Optional[list[float]] = None  # p50, p99, max: round trip or state to state
    cpu_us_per_step: dict[str, float] = field(default_factory=dict)  # process -> CPU us
    bag_bytes: Optional[int] = None
    bag_messages: Optional[int] = None
    rss: dict[str, list[tuple[float, int]]] = field(default_factory=dict)  # (s, bytes)
    note: str = ''


def spread3(values: np.ndarray) -> list[float]:
    """p50, p99, max."""
    return [float(np.percentile(values, 50)), float(np.percentile(values, 99)),
            float(values.max())]


def rate_from_states(times_ns: np.ndarray, warmup: int, steps: int
                     ) -> tuple[float, int, float, list[float]]:
    """(steps/s, steps timed, wall s, period p50/p99/max [us]) after ``warmup`` states."""
    t = times_ns[warmup:warmup + steps + 1]
    if t.size < 2:
        raise BenchError(f'only {times_ns.size} states recorded; need more than {warmup}')
    wall = (t[-1] - t[0]) / NS_PER_S
    return (t.size - 1) / wall, int(t.size - 1), float(wall), spread3(np.diff(t) / 1e3)


class RssSampler:
    """VmRSS of named processes every ``period_s``; ``pids()`` is asked each time."""

    def __init__(self, pids: Callable[[], dict[str, int]], period_s: float = RSS_PERIOD_S
                 ) -> None:
        self._pids = pids
        self._period_s = period_s
        self._t0 = time.monotonic()
        self._next = self._t0
        self.samples: dict[str, list[tuple[float, int]]] = {}

    def __call__(self) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self._period_s
        for name, pid in self._pids().items():
            rss = rss_bytes(pid)
            if rss is not None:
                self.samples.setdefault(name, []).append((now - self._t0, rss))


def pingpong(params: Path, work: Path, steps: int, warmup: int, timeout: float,
             clock: bool, record: bool, events: bool = False, bare: bool = False
             ) -> LoopResult:
    """bench/pingpong.py, optionally with /clock + use_sim_time and the real recorder.

    ``events``, ``bare``: both ends under bench/whatif.py with ``--events`` (rclpy's
    EventsExecutor), ``--bare`` (no QoS event handlers).
    """
    what_if = ['--events'] * events + ['--bare'] * bare
    script = ([WHATIF, *what_if] if what_if else []) + [str(BENCH_DIR / 'pingpong.py')]
    flags = ['--clock'] if clock else []
    children: list[Child] = []
    bag_dir = work / 'bag'
    try:
        if record:
            children.append(start('recorder', ['-m', MODULES['recorder']] + node_args(
                'recorder', params, bag_dir, sim_time=clock), work / 'logs', node=True))
        pong = start('pong', [*script, 'pong', '--lifetime', str(STARTUP_TIMEOUT_S + timeout)]
                     + flags, work / 'logs')
        children.append(pong)
        ping = start('ping', [*script, 'ping', '--steps', str(steps), '--warmup', str(warmup),
                              '--timeout', str(timeout), '--subscribers', str(1 + record)]
                     + flags, work / 'logs')
        children.append(ping)
        wait_children(lambda: 'warm' in ping.output(), STARTUP_TIMEOUT_S + timeout,
                      'the ping-pong warm-up', children)
        before = cpu_of(children)
        wait_children(lambda: not ping.running(), timeout, f'{steps} round trips', children)
        after = cpu_of(children)
        deadline = time.monotonic() + PONG_EXIT_S  # pong leaves by itself once ping has gone
        while pong.running() and time.monotonic() < deadline:
            time.sleep(POLL_S)
    finally:
        stop_rig(children)
    result = json.loads(ping.output().splitlines()[-1])
    what = 'ping-pong' + (' + /clock' if clock else '') + (' + recorder' if record else '') \
        + (', EventsExecutor' if events else '') + (', no QoS event handlers' if bare else '')
    out = LoopResult(what, result['steps'] / result['seconds'], result['steps'],
                     result['seconds'], [result['rtt_us'][k] for k in ('p50', 'p99', 'max')],
                     cpu_per_step(before, after, steps))
    if record:
        out.bag_bytes = bag_size(bag_dir)
        out.bag_messages = bag.info(bag_dir)['message_count']
    return out


def lockstep_nodes(params: Path, work: Path, steps: int, warmup: int, record: bool,
                   timeout: float, sample_rss: bool = False, sim_time: bool = True,
                   events: bool = False, rss_period_s: float = RSS_PERIOD_S,
                   profile_dir: Optional[Path] = None, bare: bool = False,
                   in_process: bool = False) -> LoopResult:
    """Plant + controller (+ recorder) in lockstep for ``warmup + steps`` steps.

    ``in_process`` (with ``record``): the recorder in the plant's process.

    With the recorder, the rate comes from the bag's state publish times; without, from the
    plant's /diagnostics: steps against this process's receive times, from the first report
    after the warm-up to the plant's last (sent when it stops). The monitor listens to
    ``tether/state`` until state 0 (the plant waits for it, so the monitor is matched
    before the loop starts), then leaves the loop alone.
    """
    total = warmup + steps
    bag_dir = work / 'bag' if record else None
    monitor = Monitor()
    states = monitor.tap(STATE_TOPIC)  # the plant waits for it: the monitor is on the graph
    children: list[Child] = []
    try:
        children = start_rig(params, work / 'logs', ['-p', f'stop_after_steps:={total}'],
                             bag_dir, sim_time, listeners=1, events=events,
                             profile_dir=profile_dir, bare=bare, in_process=in_process)
        plant = children[-1]
        pids = {c.name: c.pid for c in children}
        sampler = RssSampler(lambda: pids, rss_period_s)
        idle = sampler if sample_rss else (lambda: None)
        monitor.spin_until(lambda: bool(states.stamps), STARTUP_TIMEOUT_S, 'state 0',
                           children, idle)
        monitor.untap(STATE_TOPIC)  # off the loop's path from here on
        monitor.spin_until(lambda: monitor.last_step() >= warmup or not plant.running(),
                           timeout, f'{warmup} warm-up steps', children, idle)
        if monitor.last_step() < warmup:
            raise BenchError(f'the plant stopped before its diagnostics reported {warmup} '
                             'steps')
        first, before = monitor.plant_diagnostics[-1], cpu_of(children)
        monitor.spin_until(lambda: not plant.running(), timeout, f'{total} lockstep steps',
                           children, idle)
        after = cpu_of(children)
        monitor.spin_for(DRAIN_S)
        last = monitor.plant_diagnostics[-1]
    finally:
        try:
            stop_rig(children)
        finally:
            monitor.close()
    done = int(last[1]['step']) - int(first[1]['step'])
    cpu = cpu_per_step(before, after, done)
    what = 'plant + controller' + (' + recorder' if record else '') + \
        (' in the plant\'s process' if in_process else '') + \
        ('' if sim_time else ', use_sim_time off') + (', EventsExecutor' if events else '') \
        + (', no QoS event handlers' if bare else '')
    if bag_dir is None:
        wall = last[0] - first[0]
        if done <= 0 or wall <= 0.0:
            raise BenchError('the plant diagnostics show no progress')
        return LoopResult(what, done / wall, done, wall, None, cpu, rss=sampler.samples)
    rate, n, wall, period = rate_from_states(publish_times(bag_dir, STATE_TOPIC), warmup,
                                             steps)
    return LoopResult(what, rate, n, wall, period, cpu, bag_size(bag_dir),
                      bag.info(bag_dir)['message_count'], sampler.samples)


def lockstep_cli(params: Path, work: Path, steps: int, warmup: int, timeout: float,
                 sample_rss: bool = False, rss_period_s: float = RSS_PERIOD_S,
                 recording: str = 'node') -> LoopResult:
    """``tether-hil run --recording RECORDING`` in lockstep for ``warmup + steps`` steps;
    the rate from its bag.

    Its exit status 1 (the run finished, a replay check failed) still gives a valid
    figure; the failed checks are kept in ``LoopResult.note``.
    """
    config = load_plant_config(params)
    orbits = (warmup + steps) * config.control_period / config.system.orbit_period
    bag_dir = work / 'bag'
    cli = start('tether-hil-run', ['-m', 'tether_hil.cli', 'run', '--params-file', str(params),
                                   '--orbits', repr(orbits), '--bag', str(bag_dir),
                                   '--recording', recording],
                work / 'logs')
    names = {module: name for name, module in MODULES.items()} | {IN_PROCESS_MODULE: 'plant'}

    def pids() -> dict[str, int]:  # the nodes (the CLI itself reads the bag at the end)
        out = {}
        for pid in descendants(cli.pid):
            try:
                argv = Path(f'/proc/{pid}/cmdline').read_bytes().decode().split('\0')
            except OSError:
                continue
            out.update({names[a]: pid for a in argv if a in names})
        return out
    sampler = RssSampler(pids, rss_period_s)
    try:
        wait_children(lambda: cli.exited() is not None, STARTUP_TIMEOUT_S + timeout,
                      'tether-hil run to finish', [],
                      sampler if sample_rss else lambda: None)
    finally:
        code = cli.stop()
    if code not in (0, 1):
        raise BenchError(f'tether-hil run exited with status {code}:\n{cli.tail()}')
    rate, n, wall, period = rate_from_states(publish_times(bag_dir, STATE_TOPIC), warmup,
                                             steps)
    failed = [line for line in cli.output().splitlines() if line.startswith('FAIL')]
    what = 'tether-hil run' + ('' if recording == 'node' else f' --recording {recording}')
    return LoopResult(what, rate, n, wall, period, {}, bag_size(bag_dir),
                      bag.info(bag_dir)['message_count'], sampler.samples,
                      note='; '.join(failed))


# --- start-up -------------------------------------------------------------------------

def log_time(child: Child, node: str, text: str) -> float:
    """System time [s] of the first INFO line of ``node`` that starts with ``text``."""
    match = re.search(LOG_STAMP.format(node=re.escape(node), text=re.escape(text)),
                      child.output())
    if match is None:
        raise BenchError(f'{child.name}: no log line "[{node}]: {text}..."; output:\n'
                         f'{child.tail()}')
    return float(match.group(1))


def startup(params: Path, work: Path) -> dict[str, float]:
    """Milliseconds from spawning controller and plant (no recorder) to their milestones.

    ``plant_up`` and ``controller_law``: the plant's "lockstep mode" and the controller's
    "law:" log lines, written once each node is constructed (the controller's after the
    derivation). ``first_state``: the source time of state 0, seen by the monitor, which
    listens before the nodes start and which the plant waits for as well as for the
    controller. ``first_command``: the plant's "stopped after 1 steps" line (it runs with
    ``stop_after_steps:=1``), written once it has applied the first command.
    """
    monitor = Monitor()
    children: list[Child] = []
    states = monitor.tap(STATE_TOPIC)
    try:
        children = start_rig(params, work / 'logs', ['-p', 'stop_after_steps:=1'], None,
                             listeners=1)
        plant = children[-1]
        monitor.spin_until(lambda: not plant.running(), STARTUP_TIMEOUT_S,
                           'the plant to apply its first command and stop', children)
    finally:
        try:
            stop_rig(children)
        finally:
            monitor.close()
    controller, plant = children
    spawn = min(c.started_ns for c in children) / NS_PER_S
    if 0 not in states.stamps:
        raise BenchError('the monitor did not receive state 0')
    return {
        'plant_up': 1e3 * (log_time(plant, PLANT_NODE, 'lockstep mode') - spawn),
        'controller_law': 1e3 * (log_time(controller, CONTROLLER_NODE, 'law:') - spawn),
        'first_state': 1e3 * (states.source_ns[states.stamps.index(0)] / NS_PER_S - spawn),
        'first_command': 1e3 * (log_time(plant, PLANT_NODE, 'stopped after 1 steps')
                                - spawn),
    }


# --- real time ------------------------------------------------------------------------

@dataclass
class RealtimeResult:
    wall_period_ms: float
    seconds: float
    steps: int
    source_period_us: list[float]  # p50, p99, max between the plant's publish stamps
    receive_period_us: list[float]  # p50, p99, max between the monitor's callbacks
    late: int  # plant periods longer than 1.5 wall periods
    overruns: int  # the plant's own count (diagnostics) over the window
    missed: int  # states in the window the monitor did not receive


def realtime(params: Path, work: Path, wall_period_s: float, seconds: float
             ) -> RealtimeResult:
    """The rig (with recorder) in realtime mode, one step per ``wall_period_s``."""
    config = load_plant_config(params)
    scale = config.control_period / wall_period_s
    params = plant_params(params, work, mode='realtime', time_scale=scale)
    if load_plant_config(params).mode != 'realtime':
        raise BenchError(f'{params}: the plant would not run in realtime mode')
    monitor = Monitor()
    children: list[Child] = []
    states = monitor.tap(STATE_TOPIC)
    try:
        children = start_rig(params, work / 'logs', [], work / 'bag', listeners=1)
        warm = int(1.0 / wall_period_s)  # one wall second of steps
        monitor.spin_until(lambda: len(states.stamps) > warm and monitor.plant_diagnostics,
                           STARTUP_TIMEOUT_S, 'the realtime loop to start', children)
        n0, first = len(states.stamps), monitor.plant_diagnostics[-1][1]
        end = time.monotonic() + seconds
        monitor.spin_until(lambda: time.monotonic() >= end, seconds + 5.0,
                           f'{seconds:g} s of realtime steps', children)
        n1, last = len(states.stamps), monitor.plant_diagnostics[-1][1]
        if last['mode'] != 'realtime':
            raise BenchError(f'the plant runs in {last["mode"]} mode, not realtime')
    finally:
        try:
            stop_rig(children)
        finally:
            monitor.close()
    stamps = np.asarray(states.stamps[n0:n1], dtype=np.int64)
    src = np.asarray(states.source_ns[n0:n1], dtype=np.int64)
    rcv = np.asarray(states.received_ns[n0:n1], dtype=np.int64)
    if stamps.size < 3:
        raise BenchError(f'only {stamps.size} states in {seconds:g} s of realtime mode')
    dsrc = np.diff(src) / 1e3
    period_ns = round(config.control_period * NS_PER_S)
    return RealtimeResult(
        wall_period_ms=wall_period_s * 1e3, seconds=float((src[-1] - src[0]) / NS_PER_S),
        steps=int(stamps.size - 1), source_period_us=spread3(dsrc),
        receive_period_us=spread3(np.diff(rcv) / 1e3),
        late=int(np.sum(dsrc > 1.5e6 * wall_period_s)),
        overruns=int(last['overruns']) - int(first['overruns']),
        missed=int((stamps[-1] - stamps[0]) // period_ns + 1 - stamps.size))
