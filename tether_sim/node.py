"""The plant node ``tether_plant``: :class:`tether_sim.plant.Plant` on ROS topics.

Thin wiring only: the parameter table in :mod:`tether_sim.params` (``PLANT_PARAMS``), the
physics and faults in :mod:`tether_sim.plant`, the command verdicts in
:mod:`tether_sim.command_policy`, the realtime loop thread in :mod:`tether_sim.loop`, the wire
format in :mod:`tether_rig.messages`. Modes, start and stop, fail-safe, topics, diagnostics
and exit status: README "ROS users" and "Fail-safe".
"""
from __future__ import annotations

import sys
import threading
import time
from typing import Any, Callable, Mapping, NoReturn, Optional

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from tether_rig import changes, messages, sections
from tether_rig.errors import ConfigError
from tether_rig.names import PLANT_NODE
from tether_rig.params import SHARED_PARAMS
from tether_rig.runtime import (EXIT_FAILURE, NodeStopped, RigNode, declare_spec_parameters,
                                run_node, spec_values)
from tether_sim.command_policy import (Command, CommandGate, RealtimeHold, Verdict,
                                       lockstep_fail_safe_due)
from tether_sim.faults import SILENCED, STUCK_EVENT
from tether_sim.integrator import UnphysicalStateError
from tether_sim.latency import LatencyHistogram
from tether_sim.loop import (DeadlineSchedule, SpinMargin, process_threads, request_realtime,
                             run_loop)
from tether_sim.params import PLANT_PARAMS, PLANT_RUNTIME_PARAMS, PlantConfig
from tether_sim.plant import Plant

RESEND_START_S = 0.075  # lockstep: re-send an unanswered state before the first command
RESEND_RUNNING_S = 1.0  # ... and once commands have come (wall time)
RESEND_CHECK_S = 0.025
START_CHECK_S = 0.025
DIAGNOSTICS_PERIOD_S = 1.0  # wall time
WARN_THROTTLE_S = 2.0
PAIRED_MARK = 'first command accepted'  # in the log: a controller drives the plant
ACK_WAIT_S = 10.0  # how long a stopping node waits for its last messages to be delivered
SPECS = SHARED_PARAMS + PLANT_PARAMS
# (resolved topic, CDR bytes, publish time [ns, system clock]) of each message sent or received
WireTap = Callable[[str, bytes, int], None]
SWITCH_INTERVAL_S = 1e-4  # realtime: the loop thread waits at most this for the GIL
STEP_SWITCH_INTERVAL_S = 5e-3  # ... and keeps it this long once its step has begun


# --- the plant node ------------------------------------------------------------------------

class PlantNode(RigNode):
    """Publishes ``tether/state`` and ``/clock``, steps on ``tether/tension_command``."""

    def __init__(self, tap: Optional[WireTap] = None) -> None:
        """``tap``: called with the bytes of each state and /clock message just published
        (serialized once) and of each command received (:mod:`tether_hil.rig.inprocess`
        records them)."""
        super().__init__(PLANT_NODE)
        self.tap = tap
        try:
            self.config = PlantConfig.from_values(declare_spec_parameters(self, SPECS))
            self.plant = Plant(self.config)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        self.nominal_tension = self.plant.nominal_tension
        self.applied_tension = 0.0  # T held over the step that led to the current state
        self.requested_tension = 0.0  # T that entered the command path for that step
        self.gate = CommandGate(self.get_parameter('pairing_token').value,
                                self.config.mode == 'lockstep',
                                sealed=self.config.command_seal == 'required')
        self.command_publishers = 0  # the most publishers seen at once on the command topic
        self.foreign_clock_publishers = 0  # the most seen at once on /clock besides this one
        self._repairs_logged = 0
        self.resends = 0
        self.late_commands = 0  # realtime: steps taken before the current state's answer came
        self.latency = LatencyHistogram()  # state published -> its command received [s]
        self.lockstep_fail_safe_steps = 0
        self.fail_safe = False
        self._scheduled_events: frozenset = frozenset()
        self.started = False
        self.stopped: Optional[tuple[str, str]] = None  # (level, reason) once halted
        self.hold = RealtimeHold(self.nominal_tension, self.timeout_ns(),
                                 self.plant.stamp_ns)
        self._rate_mark = (time.monotonic(), self.plant.step_index)
        # realtime: the loop thread (tether_sim.loop) against the executor's callbacks
        self.lock = threading.Lock()
        self.schedule = DeadlineSchedule(self.wall_step_ns())
        self.spin = SpinMargin(self.wall_step_ns())
        self.scheduling = 'none (lockstep)' if self.config.mode == 'lockstep' else 'not started'
        self.executor_scheduling = 'normal'
        self._stop_loop = threading.Event()
        self._loop: Optional[threading.Thread] = None
        self._loop_end: Optional[object] = None  # (code, reason) or the loop's exception

        self.state_pub = self.create_publisher(JointState, messages.STATE_TOPIC,
                                               messages.rig_qos(topic=messages.STATE_TOPIC))
        self.true_pub = self.create_publisher(JointState, messages.STATE_TRUE_TOPIC,
                                              messages.rig_qos(topic=messages.STATE_TRUE_TOPIC))
        self.clock_pub = self.create_publisher(ClockMsg, messages.CLOCK_TOPIC,
                                               messages.rig_qos(topic=messages.CLOCK_TOPIC))
        self.diag_pub = self.create_publisher(DiagnosticArray, messages.DIAGNOSTICS_TOPIC, 10)
        self.command_sub = self.create_subscription(
            JointState, messages.COMMAND_TOPIC,
            self.on_command if tap is None else self.on_command_bytes,
            messages.rig_qos(publisher=False), raw=tap is not None)
        self.check_then_apply(self.check_change, self.apply_change, 'old values kept', SPECS)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.diagnostics_tick, clock=self.steady)
        self._diagnostics_due = False  # realtime: the loop publishes the report
        self.loop_guard = self.create_guard_condition(self.on_loop_end)
        self.start_timer = self.create_timer(START_CHECK_S, self.start_when_subscribed,
                                             clock=self.steady)
        self.get_logger().info(
            f'{self.config.mode} mode, control period {self.config.control_period:g} s, '
            f'physics step {self.config.physics_period:g} s, '
            f'nominal tension {self.nominal_tension:.6g} N; waiting for {self.start_wait()}')
        faults = self.config.faults.active()
        if faults:
            self.get_logger().warning(f'injecting faults: {"; ".join(faults)}')

    def start_wait(self) -> str:
        """What the first state waits for, in words."""
        nodes = ', '.join(self.wanted_nodes())
        return (f'{self.config.wait_for_subscribers} subscriber(s) on {messages.STATE_TOPIC}'
                + (f' and {nodes} on both state topics' if nodes else ''))

    def wanted_nodes(self) -> list[str]:
        return [sections.node_name(n, self.get_namespace()) for n in self.config.wait_for_nodes]

    def subscribed(self) -> bool:
        """True once ``wait_for_subscribers`` match tether/state, each of ``wait_for_nodes``
        has a subscription on both state topics, and every subscription the graph shows
        there that can match (type, QoS) has. The states are volatile
        (:func:`tether_rig.messages.rig_qos`): a subscriber matched after the first state
        never gets it, and a count alone may be made by others (a second controller, an
        echo) before the recorder's subscription matched."""
        if self.state_pub.get_subscription_count() < self.config.wait_for_subscribers:
            return False
        wanted = set(self.wanted_nodes())
        for pub in (self.state_pub, self.true_pub):
            readers = self.matchable_subscriptions(pub.topic_name)
            if pub.get_subscription_count() < len(readers) or not wanted.issubset(
                    sections.fully_qualified(i.node_name, i.node_namespace) for i in readers):
                return False
        return True

    def matchable_subscriptions(self, topic: str) -> list:
        """The graph's subscriptions on ``topic`` that can match this node's publisher."""
        me = (self.get_namespace(), self.get_name())
        mine = [i for i in self.get_publishers_info_by_topic(topic)
                if (i.node_namespace, i.node_name) == me]
        if not mine:  # not yet in this node's own graph
            return []
        return [i for i in self.get_subscriptions_info_by_topic(topic)
                if i.topic_type == mine[0].topic_type and qos_check_compatible(
                    mine[0].qos_profile, i.qos_profile)[0] != QoSCompatibility.ERROR]

    def start_when_subscribed(self) -> None:
        if not self.subscribed():
            return
        self.destroy_timer(self.start_timer)
        self.started = True
        if self.config.mode == 'lockstep':
            self.create_timer(RESEND_CHECK_S, self.resend_if_unanswered, clock=self.steady)
            self.publish_state()
            return
        priority = self.config.realtime_priority
        if priority:  # every thread so far (the executor's, the middleware's) just below the
            # loop's, so none holding the GIL or a DDS lock is preempted while the loop waits
            self.executor_scheduling = request_realtime(max(1, priority - 1),
                                                        process_threads())
        with self.lock:
            self.publish_state(messages.NO_COMMAND)
            self.schedule.start(time.monotonic_ns())
        self.start_loop()

    def start_loop(self) -> None:
        """Realtime: start the loop thread (``bench/timer_plant.py`` puts the former rclpy
        timer here instead, to measure the two side by side)."""
        self._loop = threading.Thread(target=self.realtime_loop, name='plant-loop', daemon=True)
        self._loop.start()

    # --- stepping ---------------------------------------------------------------------

    def publish_state(self, command_stamp_ns: Optional[int] = None) -> None:
        """/clock, the measured state, then the true state (realtime: with the stamp of the
        command requested over the step, ``NO_COMMAND`` for the nominal tension), both
        sealed with the run's token (:func:`tether_rig.messages.seal_state`). All
        three are built first and the state follows /clock at once: in realtime the
        state's send time is what a consumer sees of the step's timing."""
        stamp = self.plant.stamp_ns
        clock = messages.clock_msg(stamp)
        self.state_msg = messages.state_to_msg(self.plant.measured, stamp, self.applied_tension)
        true = messages.state_to_msg(self.plant.state, stamp, self.applied_tension,
                                     self.requested_tension, command_stamp_ns)
        messages.seal_state(self.state_msg, self.gate.token, messages.STATE_TOPIC)
        messages.seal_state(true, self.gate.token, messages.STATE_TRUE_TOPIC)
        self.send(self.clock_pub, clock)
        self.send(self.state_pub, self.state_msg)
        self._published_at = self._pending_since = time.monotonic()
        self.send(self.true_pub, true)
        self.gate.published(self._published_at)

    def send(self, pub, msg) -> None:
        """Publish ``msg``; with a tap, serialized once and the same bytes to the tap."""
        if self.tap is None:
            pub.publish(msg)
            return
        data = messages.serialize(msg)
        pub.publish(data)
        self.tap(pub.topic_name, data, time.time_ns())

    def on_command_bytes(self, data: bytes, info: dict) -> None:
        """With a tap: the command's bytes to the tap, then :meth:`on_command`."""
        self.tap(self.command_sub.topic_name, data, info['source_timestamp'])
        self.on_command(messages.deserialize(data, messages.COMMAND_TOPIC))

    def advance(self, tension: float) -> None:
        """Lockstep: one control period with ``tension`` requested, the next state out."""
        stop = self.step_plant(tension)
        if stop is not None:
            self.halt(*stop)

    def step_plant(self, tension: float, command_stamp_ns: Optional[int] = None
                   ) -> Optional[tuple[int, str]]:
        """One step with ``tension`` requested, then the next state goes out; returns
        (exit code, reason) when the node must stop there, else None."""
        try:
            report = self.plant.step(tension)
        except UnphysicalStateError as err:
            return (EXIT_FAILURE, f'integration stopped at step {self.plant.step_index} '
                    f'(t = {self.plant.stamp_ns / messages.NS_PER_S:g} s): {err}')
        self.applied_tension = report.applied_tension
        self.requested_tension = tension
        scheduled = report.events & {SILENCED, STUCK_EVENT}
        if scheduled != self._scheduled_events:
            self._scheduled_events = scheduled
            self.get_logger().warning(
                'scheduled fault(s) ' + (', '.join(sorted(scheduled)) or 'over') + ' at t = '
                f'{(self.plant.stamp_ns - self.plant.period_ns) / messages.NS_PER_S:g} s')
            self.publish_diagnostics()
        self.publish_state(command_stamp_ns)
        last = self.config.stop_after_steps
        if last and self.plant.step_index >= last:
            return (0, f'stopped after {self.plant.step_index} steps (stop_after_steps)')
        return None

    def halt(self, code: int, reason: str) -> NoReturn:
        """Stop stepping, report ``reason`` on /diagnostics and end the node with ``code``.

        Waits (at most ``ACK_WAIT_S`` each) until subscribers have the last state and
        report, so a recorder keeps the end of the run.
        """
        if code:
            self.stopped = ('ERROR', reason)
        elif self.foreign_commands:  # the last report still says so
            self.stopped = ('WARN', f'{reason}; {self.foreign_commands} foreign command(s) '
                            'refused (not sealed by the paired controller)')
        else:
            self.stopped = ('OK', reason)
        if code:
            self.get_logger().error(reason)
        else:
            self.get_logger().info(reason)
        self.count_command_publishers()
        self.count_clock_publishers()
        self.publish_diagnostics()
        for pub in (self.state_pub, self.true_pub, self.clock_pub, self.diag_pub):
            pub.wait_for_all_acked(Duration(seconds=ACK_WAIT_S))
        raise NodeStopped(code)

    def on_command(self, msg: JointState) -> None:
        """Judge the command (:class:`tether_sim.command_policy.CommandGate`) and use it."""
        with self.lock:
            self.judge(msg)

    def judge(self, msg: JointState) -> None:
        command: Optional[Command] = None
        try:
            command = Command(*messages.command_fields(msg))
        except ValueError as err:
            why = str(err)
        verdict = self.gate.judge(command, self.plant.stamp_ns if self.started else None,
                                  time.monotonic())
        if verdict is Verdict.ACCEPTED:
            self.use(command)
        elif verdict is Verdict.FOREIGN:
            self.refuse_foreign(command)
        elif verdict in (Verdict.BAD, Verdict.NON_FINITE):
            if command is not None:
                why = f'non-finite tension {command.tension!r}'
            self.get_logger().warning(
                f'ignoring bad command #{self.bad_commands}: {why}',
                throttle_duration_sec=WARN_THROTTLE_S)

    @property
    def accepted_commands(self) -> int:
        return self.gate.count(Verdict.ACCEPTED)

    @property
    def bad_commands(self) -> int:
        return self.gate.count(Verdict.BAD) + self.gate.count(Verdict.NON_FINITE)

    @property
    def foreign_commands(self) -> int:
        return self.gate.count(Verdict.FOREIGN)

    def use(self, command: Command) -> None:
        """An accepted command: lockstep steps with it, realtime holds it."""
        if self.accepted_commands == 1:  # tether-hil run --controller external waits for it
            self.get_logger().info(f'{PAIRED_MARK}: controller instance '
                                   f'{self.gate.instance or "none (command_seal off)"}')
        if self.gate.repaired > self._repairs_logged:
            self._repairs_logged = self.gate.repaired
            self.get_logger().warning(f'paired with a new controller instance '
                                      f'{self.gate.instance} (the previous one stopped answering)')
        if command.stamp_ns == self.plant.stamp_ns:
            self.latency.add(time.monotonic() - self._pending_since)
        if self.config.mode == 'lockstep':
            self.set_fail_safe(False, '')
            self.advance(command.tension)
        else:
            self.hold.hold(command.stamp_ns, command.tension)

    def refuse_foreign(self, command: Command) -> None:
        """Count and log (``warn_foreign``: throttled, naming the publishers on the
        command topic) a command the paired controller did not seal."""
        if self.foreign_commands == 1:
            self.publish_diagnostics()  # WARN at once, not at the next report
        self.warn_foreign(messages.COMMAND_TOPIC, (
            f'refusing foreign command #{self.foreign_commands} (T = {command.tension!r} N '
            f'for t = {command.stamp_ns / messages.NS_PER_S:g} s): not sealed by the paired '
            'controller (pairing_token)'))

    def resend_if_unanswered(self) -> None:
        """Lockstep: re-send the pending state, or step it fail-safe after the timeout."""
        now = time.monotonic()
        timeout = self.config.lockstep_timeout
        if lockstep_fail_safe_due(self.accepted_commands > 0, timeout,
                                  now - self._pending_since):
            self.set_fail_safe(True, f'no tension command for {timeout:g} s of wall time '
                               '(lockstep_timeout)')
            self.lockstep_fail_safe_steps += 1
            self.advance(self.nominal_tension)
            return
        after = RESEND_RUNNING_S if self.accepted_commands else RESEND_START_S
        if now - self._published_at >= after:
            self.resends += 1
            self.send(self.state_pub, self.state_msg)
            self._published_at = time.monotonic()

    def wall_step_ns(self) -> int:
        """Realtime: the wall period of one step [ns], physics_period / time_scale."""
        return max(1, round(self.config.physics_period / self.config.time_scale
                            * messages.NS_PER_S))

    def timeout_ns(self) -> int:
        return round(self.config.command_timeout * messages.NS_PER_S)

    @property
    def overruns(self) -> int:
        return self.schedule.overruns

    def realtime_loop(self) -> None:
        """The loop thread: scheduling asked for, then :func:`tether_sim.loop.run_loop`
        until a stop; a stop or a crash is handed to the executor (``on_loop_end``)."""
        self.scheduling = request_realtime(self.config.realtime_priority)
        if self.config.realtime_priority:
            self.scheduling += f'; executor and middleware: {self.executor_scheduling}'
        self.get_logger().info(f'realtime loop: one step every {self.wall_step_ns()} ns of '
                               f'wall time; {self.scheduling}')
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            run_loop(self.schedule, self.realtime_step, self._stop_loop, self.lock, self.spin)
        except Exception as err:  # noqa: BLE001 (re-raised in the executor: a crash)
            self._loop_end = err
        if self._loop_end is not None:
            self.loop_guard.trigger()

    def realtime_step(self) -> bool:
        """One realtime step (the lock held); False once the node must stop. While it runs
        the GIL's switch interval is long, so the executor thread, taking a command that
        arrived meanwhile, cannot take the GIL from the step half-way (it waits for the
        lock anyway); between steps it is short, so the loop gets the GIL at once."""
        sys.setswitchinterval(STEP_SWITCH_INTERVAL_S)
        try:
            return self._realtime_step()
        finally:
            sys.setswitchinterval(SWITCH_INTERVAL_S)

    def _realtime_step(self) -> bool:
        if not self.config.plant_rate and not self.hold.answered(self.plant.stamp_ns):
            self.late_commands += 1  # (at a plant_rate, commands answer few steps' states)
        tension, stale, stamp = self.hold.applying(self.plant.stamp_ns)
        self.set_fail_safe(stale, f'no fresh tension command for more than '
                           f'{self.config.command_timeout:g} s of simulation time')
        self._loop_end = self.step_plant(tension,
                                         messages.NO_COMMAND if stamp is None else stamp)
        if self._diagnostics_due and self._loop_end is None:
            self._diagnostics_due = False
            self.publish_diagnostics()
        return self._loop_end is None

    def on_loop_end(self) -> None:
        """In the executor: the loop thread stopped (its last step, an unphysical state)
        or crashed."""
        end = self._loop_end
        if isinstance(end, BaseException):
            raise end
        if end is not None:
            self.halt(*end)

    def destroy_node(self) -> None:
        self._stop_loop.set()
        if self._loop is not None and self._loop is not threading.current_thread():
            self._loop.join(ACK_WAIT_S)
        super().destroy_node()

    def set_fail_safe(self, on: bool, why: str) -> None:
        """Enter or leave fail-safe; log and report a transition."""
        if on == self.fail_safe:
            return
        self.fail_safe = on
        if on:
            self.get_logger().warning(f'fail-safe: {why}; holding the nominal tension '
                                      f'{self.nominal_tension:.6g} N')
        else:
            self.get_logger().info('fresh tension commands again: leaving fail-safe')
        self.publish_diagnostics()

    # --- parameters and diagnostics --------------------------------------------------

    def check_change(self, params: list[Parameter]) -> PlantConfig:
        """on_set: the configuration of the whole new set; ConfigError refuses it (only
        ``PLANT_RUNTIME_PARAMS`` may change while running, ``stop_after_steps`` only to a step
        still ahead)."""
        try:
            new = spec_values(self, SPECS, params)
            config = PlantConfig.from_values(new)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        old = spec_values(self, SPECS)
        fixed = [name for name in new
                 if new[name] != old[name] and name not in PLANT_RUNTIME_PARAMS]
        if fixed:
            raise ConfigError(f'restart the plant to change {", ".join(fixed)}; only '
                              f'{", ".join(PLANT_RUNTIME_PARAMS)} can change at run time')
        if new['stop_after_steps'] != old['stop_after_steps']:
            reason = changes.stop_refusal(new['stop_after_steps'], self.plant.step_index)
            if reason is not None:
                raise ConfigError(reason)
        return config

    def apply_change(self, config: PlantConfig) -> None:
        """post_set: run with ``config`` (the realtime loop's timeout too), from the step
        out of the current state."""
        with self.lock:
            self.config = config
            self.hold.timeout_ns = self.timeout_ns()
            self._taken_at = (self.plant.stamp_ns, self.plant.step_index)

    def changes_taken(self, changed: list[tuple[str, Any, Any]], wall_ns: int) -> None:
        """Record each change from the state the plant was at when it applied the set."""
        stamp, step = self._taken_at
        for name, old, new in changed:
            self.publish_change(name, old, new, wall_ns, stamp, step)

    def diagnostic_values(self) -> Mapping[str, object]:
        now = time.monotonic()
        then, step_then = self._rate_mark
        self._rate_mark = (now, self.plant.step_index)
        rate = (self.plant.step_index - step_then) / (now - then) if now > then else 0.0
        return {
            'mode': self.config.mode,
            'started': self.started,
            'step': self.plant.step_index,
            'stamp_ns': self.plant.stamp_ns,
            'sim_time_s': self.plant.stamp_ns / messages.NS_PER_S,
            'steps_per_wall_s': f'{rate:.1f}',
            'applied_tension': self.applied_tension,
            'requested_tension': self.requested_tension,
            'clamp_count': self.plant.clamp_count,
            'fail_safe': self.fail_safe,
            'lockstep_fail_safe_steps': self.lockstep_fail_safe_steps,
            'faults': '; '.join(self.config.faults.active()) or 'none',
            'accepted_commands': self.accepted_commands,
            'bad_commands': self.bad_commands,
            'stale_commands': self.gate.count(Verdict.STALE),
            'duplicate_commands': self.gate.count(Verdict.DUPLICATE),
            'foreign_commands': self.foreign_commands,
            'paired_instance': self.gate.instance or 'none',
            'command_seal': self.config.command_seal,
            'controller': self.config.controller,
            'command_publishers': self.command_publishers,
            'foreign_clock_publishers': self.foreign_clock_publishers,
            'resends': self.resends,
            'late_commands': self.late_commands,
            'scheduling': self.scheduling,
        } | self.schedule.summary() | self.spin.summary() | self.latency.summary_ms() \
            | self.qos_values() | {
            f'fault_{event}_steps': n for event, n in self.plant.faults.counts.items()}

    def count_command_publishers(self) -> None:
        """The most publishers seen at once on the command topic, from the graph: the open
        bench's only way to tell a second controller (``tether-hil run`` fails on it)."""
        self.command_publishers = max(self.command_publishers,
                                      self.count_publishers(messages.COMMAND_TOPIC))

    def count_clock_publishers(self) -> None:
        """The most publishers seen at once on the clock topic this node publishes (its
        resolved name, whatever the namespace or remapping) besides its own, from the
        graph: a second clock would move every ``use_sim_time`` node's time (``tether-hil
        run`` fails on it). A rise is logged with the publishers' names."""
        topic = self.clock_pub.topic_name
        others = max(0, self.count_publishers(topic) - 1)
        if others > self.foreign_clock_publishers:
            self.get_logger().warning(
                f'{others} publisher(s) on {topic} besides this plant: '
                f'{", ".join(self.publisher_names(topic))}')
            self.foreign_clock_publishers = others

    def diagnostics_tick(self) -> None:
        """Report now, or (the realtime loop running) have the loop report right after its
        next step: the report holds the GIL for up to a millisecond, which would otherwise
        delay a step once a second, and between steps it delays none. The graph's QoS
        check runs here, in the executor."""
        self.check_qos()
        self.count_command_publishers()
        self.count_clock_publishers()
        if self._loop is not None and self._loop.is_alive():
            self._diagnostics_due = True
        else:
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        if self.stopped is not None:
            level, message = self.stopped
        elif self.conflicts:  # (before the start too: it may be why a subscriber is missing)
            level, message = 'WARN', f'QoS or type conflict: {self.conflicts[0]}'
        elif not self.started:
            level, message = 'OK', f'waiting for {self.start_wait()}'
        elif self.foreign_commands:
            level, message = 'WARN', (f'{self.foreign_commands} foreign command(s) refused '
                                      '(not sealed by the paired controller)')
        elif self.foreign_clock_publishers:
            level, message = 'WARN', (f'{self.foreign_clock_publishers} publisher(s) on '
                                      f'{self.clock_pub.topic_name} besides this plant')
        elif self.fail_safe:
            level, message = 'WARN', 'fail-safe: holding the nominal tension'
        elif self._scheduled_events:
            level, message = 'WARN', ('scheduled fault active: '
                                      + ', '.join(sorted(self._scheduled_events)))
        elif self.config.faults.active():
            level, message = 'WARN', 'faults injected: ' + '; '.join(self.config.faults.active())
        else:
            level, message = 'OK', 'running'
        self.diag_pub.publish(messages.diagnostics_msg(
            self.plant.stamp_ns, PLANT_NODE, level, message, self.diagnostic_values(),
            self.gate.token))


def main(args: Optional[list[str]] = None) -> None:
    run_node(PlantNode, PLANT_NODE, args)


if __name__ == '__main__':
    main()
