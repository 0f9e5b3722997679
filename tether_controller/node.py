"""The controller node ``tether_controller``: the derived tension law on ROS topics.

Clock (parameter ``mode``, shared with the plant): in lockstep each ``tether/state`` gets
exactly one ``tether/tension_command``, at once; in realtime the controller runs on its own
steady-clock timer at ``control_period / time_scale``, as a hardware controller would, and
each tick answers the latest state it has received, unless it has answered that one
already (``idle_ticks`` counts such ticks). Either way a command carries the stamp of the
state it was computed from, which is how ``bag check`` recomputes it. A command is
:func:`tether_controller.safe.safe_command` (the law, clamped to the tension band), or the
fail-safe nominal tension ``-m u`` when the message is malformed, the state non-finite or
implausible (``check_state``: |phi| at the singular limit, l <= 0) or the law gives a
non-finite tension (a throttled warning and a counter say so; a non-finite or out-of-band
tension is never sent). Law mpc answers through its planner (:mod:`tether_controller.law.mpc`;
lockstep: the solve, when due, before the answer; realtime: in a thread, the ticks answering
from the plan in force). Each command carries the seal of :mod:`tether_rig.pairing` in
``header.frame_id``: this process's random instance id and a MAC keyed with
``pairing_token``, which the plant checks (:mod:`tether_sim.command_policy`). A state is
answered only if it carries the plant's seal with the same token; any other (a node
publishing on the state topic) is counted as ``foreign_states`` (WARN on /diagnostics).

Parameters: ``SHARED_PARAMS`` + ``CONTROLLER_PARAMS``, checked and derived at start-up
(bad values exit with status 2). At run time a change is checked as a whole new set
(config and derivation); a refused one returns the reason and the old law keeps running,
an accepted one swaps the law in a single assignment; ``pairing_token`` (the plant would
refuse every later command), ``mode`` and ``time_scale`` cannot change at run time
(:func:`tether_rig.changes.refusal`); each change taken is recorded on
``tether/parameter_changes`` with the first state answered under it. ``use_sim_time``
(declared by rclpy) only stamps ``/diagnostics``; every other timing is wall time.

Diagnostics (``/diagnostics``, status ``tether_controller``) once a second of wall time:
law, lambda, predicted decay, counts, the reason of the last fail-safe and the last compute
time (law mpc: its plans, rejected solves, fallbacks and the last solve's time); WARN when
a fail-safe command went out since the previous report, or while a peer on the graph
cannot talk to the controller (``qos_conflicts``; :class:`tether_rig.runtime.RigNode`).
"""
from __future__ import annotations

import time
from typing import Any, Optional

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from tether_controller.law import TensionLaw, derive
from tether_controller.law.mpc import controller_answer, mpc_values
from tether_controller.params import CONTROLLER_PARAMS, ControllerConfig
from tether_rig import messages, pairing
from tether_rig.errors import ConfigError
from tether_rig.names import CONTROLLER_NODE
from tether_rig.params import SHARED_PARAMS
from tether_rig.runtime import RigNode, declare_spec_parameters, run_node, spec_values
from tether_sim.params import check_clock

SPECS = SHARED_PARAMS + CONTROLLER_PARAMS
DIAGNOSTICS_PERIOD_S = 1.0  # wall time
WARN_THROTTLE_S = 2.0


class ControllerNode(RigNode):
    """Sends ``tether/tension_command``: per state (lockstep) or per tick (realtime)."""

    def __init__(self) -> None:
        super().__init__(CONTROLLER_NODE)
        try:
            values = declare_spec_parameters(self, SPECS)
            self.law: TensionLaw = derive(ControllerConfig.from_values(values))
            wall = check_clock(values['mode'], values['control_period'], values['time_scale'])
        except (ValueError, RuntimeError) as err:
            raise ConfigError(str(err)) from None
        self.mode = self.get_parameter('mode').value
        self.answer = controller_answer(self.law, self.mode)  # swapped with the law
        self.states = 0
        self.fail_safes = 0
        self.last_fail_safe = ''  # the reason of the latest one (the log is throttled)
        self._fail_safes_reported = 0
        self.clamp_count = 0
        self.compute_us = 0.0
        self.token = self.get_parameter('pairing_token').value
        self.idle_ticks = 0  # realtime: ticks with no new state to answer
        self.foreign_states = 0  # states not sealed by the paired plant: never answered
        self._latest: Optional[JointState] = None  # realtime: the state the next tick answers
        self.instance = pairing.new_instance()
        # (name, old, new, wall_ns) taken, no state answered under them yet
        self._unrecorded: list[tuple[str, Any, Any, int]] = []
        qos = messages.rig_qos()
        self.command_pub = self.create_publisher(JointState, messages.COMMAND_TOPIC, qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, messages.DIAGNOSTICS_TOPIC, 10)
        realtime = self.mode == 'realtime'
        self.state_sub = self.create_subscription(
            JointState, messages.STATE_TOPIC, self.keep_latest if realtime else self.on_state,
            messages.rig_qos(publisher=False))
        self.check_then_apply(self.check_change, self.apply_change, 'old law kept', SPECS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)
        self.tick_timer = self.create_timer(wall, self.tick, clock=steady) if realtime \
            else None
        self.log_law('law')
        self.get_logger().info(f'{self.mode} mode' + (
            f': a command every {wall:g} s of wall time' if realtime else
            ': one command per state'))

    def paired(self, msg: JointState) -> bool:
        """Whether ``msg`` is a state of the paired plant (sealed with ``pairing_token``);
        another is counted in ``foreign_states`` and logged (throttled), never answered."""
        if messages.state_sealed(msg, self.token, self.state_sub.topic_name):
            return True
        self.foreign_states += 1
        self.warn_foreign(messages.STATE_TOPIC, (
            f'ignoring foreign state #{self.foreign_states} (t = '
            f'{messages.stamp_to_ns(msg.header.stamp) / messages.NS_PER_S:g} s, frame_id '
            f'{msg.header.frame_id[:40]!r}): not sealed by the paired plant (pairing_token)'))
        return False

    def keep_latest(self, msg: JointState) -> None:
        """Realtime: keep the state (of the paired plant) for the next tick."""
        if self.paired(msg):
            self._latest = msg

    def tick(self) -> None:
        """Realtime: answer the latest state, unless it was answered already."""
        msg, self._latest = self._latest, None
        if msg is None:
            self.idle_ticks += 1
        else:
            self.on_state(msg)

    def on_state(self, msg: JointState) -> None:
        """Lockstep: answer a state of the paired plant; realtime: the tick's state."""
        if self.mode == 'lockstep' and not self.paired(msg):
            return
        law, answer = self.law, self.answer  # a concurrent swap cannot mix two laws
        self.states += 1
        start = time.perf_counter()
        try:
            stamp, state, _ = messages.msg_to_state(msg)
            tension, clamped, why = answer(stamp, state)
            self.clamp_count += clamped
        except ValueError as err:
            stamp = messages.stamp_to_ns(msg.header.stamp)
            tension, why = law.nominal_tension(), str(err)
        if why is not None:
            self.fail_safes += 1
            self.last_fail_safe = f't = {stamp / messages.NS_PER_S:g} s: {why}'
            self.get_logger().warning(
                f'fail-safe #{self.fail_safes}: sending the nominal tension {tension:.6g} N '
                f'for t = {stamp / messages.NS_PER_S:g} s: {why}',
                throttle_duration_sec=WARN_THROTTLE_S)
        command = messages.command_to_msg(
            tension, stamp, pairing.seal(self.token, self.instance, stamp, tension))
        self.compute_us = (time.perf_counter() - start) * 1e6  # parse, law, message
        if self._unrecorded:  # the first state answered under the changed law
            self.record_changes(law, stamp)
        self.command_pub.publish(command)

    def changes_taken(self, changed: list[tuple[str, Any, Any]], wall_ns: int) -> None:
        """Recorded with the first state answered under them (:meth:`record_changes`)."""
        self._unrecorded += [(name, old, new, wall_ns) for name, old, new in changed]

    def record_changes(self, law: TensionLaw, stamp_ns: int) -> None:
        """The changes taken since the last answer, from the state ``stamp_ns`` on, with
        the law they gave (the record does not know the plant's step: null)."""
        summary = law.summary()
        for name, old, new, wall_ns in self._unrecorded:
            self.publish_change(name, old, new, wall_ns, stamp_ns, None, summary)
        self._unrecorded = []

    def check_change(self, params: list[Parameter]) -> Optional[tuple[TensionLaw, float]]:
        """on_set: the law and the realtime wall period [s] of the whole new set (config
        and derivation), None if it touches none of ours; ConfigError refuses it."""
        if not any(p.name in {s.name for s in SPECS} for p in params):
            return None
        try:
            values = spec_values(self, SPECS, params)
            law = derive(ControllerConfig.from_values(values))
            wall = check_clock(values['mode'], values['control_period'], values['time_scale'])
        except (ValueError, RuntimeError) as err:
            raise ConfigError(str(err)) from None
        return law, wall

    def apply_change(self, change: tuple[TensionLaw, float]) -> None:
        """post_set: swap the law (one assignment) and retime the realtime tick."""
        law, wall = change
        self.law, self.answer = law, controller_answer(law, self.mode)  # a plan starts anew
        if self.tick_timer is not None:
            self.tick_timer.timer_period_ns = round(wall * messages.NS_PER_S)
            self.tick_timer.reset()
        self.log_law('new law')

    def log_law(self, what: str) -> None:
        law = self.law
        self.get_logger().info(
            f'{what}: {law.config.law}, K = {", ".join(f"{k:.6g}" for k in law.gains)}, '
            f'lambda = {law.lam:.6g}, predicted decay {law.predicted_decay_per_orbit:.6g} '
            'rad^-2/orbit')

    def publish_diagnostics(self) -> None:
        law = self.law
        self.check_qos()
        values = {
            'law': law.config.law,
            'lambda': law.lam,
            'predicted_decay_per_orbit': law.predicted_decay_per_orbit,
            'mode': self.mode,
            'states': self.states,
            'idle_ticks': self.idle_ticks,
            'clamp_count': self.clamp_count,
            'fail_safe_count': self.fail_safes,
            'last_fail_safe': self.last_fail_safe,
            'last_compute_us': f'{self.compute_us:.1f}',
            'instance': self.instance,
            'foreign_states': self.foreign_states,
        } | mpc_values(self.answer) | self.qos_values()
        if self.fail_safes > self._fail_safes_reported:
            level, message = 'WARN', 'fail-safe nominal tension sent since the last report'
        elif self.foreign_states:
            level, message = 'WARN', (f'{self.foreign_states} foreign state(s) ignored (not '
                                      'sealed by the paired plant)')
        elif self.conflicts:
            level, message = 'WARN', f'QoS or type conflict: {self.conflicts[0]}'
        else:
            level, message = 'OK', 'running'
        self._fail_safes_reported = self.fail_safes
        self.diag_pub.publish(messages.diagnostics_msg(
            self.get_clock().now().nanoseconds, CONTROLLER_NODE, level, message, values,
            self.token))


def main(args: Optional[list[str]] = None) -> None:
    run_node(ControllerNode, CONTROLLER_NODE, args)


if __name__ == '__main__':
    main()
