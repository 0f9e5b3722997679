"""The recorder node ``tether_recorder``: the rig's topics into a rosbag2 MCAP bag.

It records ``tether/state``, ``tether/state_true``, ``tether/tension_command``,
``tether/parameter_changes``, ``/diagnostics`` and ``/clock`` as raw CDR (``raw=True``
subscriptions: exactly the bytes on the wire) with

* log time = receive time [ns]: under use_sim_time the simulation time of the plant's
  latest sealed state (:func:`tether_rig.messages.state_sealed`, never ``/clock``, which
  any node can publish: the bag's order is the plant's), else the node clock (wall time);
  publish time = the DDS source timestamp [ns] (system time), as rosbag2 Jazzy does;
* every rig topic subscribed at start (``tether/state`` once the parameters are in, see
  below; reliable, transient-local where the rig offers it, the states and /clock
  volatile as the rig publishes them, /clock best effort), so no
  message published after the recorder is up is missed, where
  subscribing on discovery lost the first commands of a lockstep run; a topic enters the bag with
  its first message, with the publishers' offered QoS and type hash from discovery;
* MCAP metadata ``tether_hil.parameters`` (the full parameter sets of ``tether_plant``,
  ``tether_controller`` and this node, fetched with parameter clients) and
  ``tether_hil.law`` (the law derived from the controller's values), and
  ``tether_hil.platform`` (this machine: :mod:`tether_hil.bag.platform`). The bag is opened at
  start, so no message waits for the other nodes; these records are written when both nodes
  have answered, or at shutdown with what was fetched (a warning names the missing nodes).
  They are a snapshot at start-up; each later change is a message of
  ``tether/parameter_changes`` (:mod:`tether_rig.changes`), reliable and transient-local
  like the command, so none published before the recorder matched is lost. The recorder's
  own parameters refuse every run-time change. ``tether/state`` alone is
  subscribed only once both nodes have answered (or once the plant says ``controller:
  external``, or after ``PARAMETER_WAIT_S``, with a warning): the plant holds its first
  state until each of its ``wait_for_nodes`` subscribes to both state topics, so a run
  that names the recorder there (``tether-hil run``, the launch file) cannot end before the
  records are in the bag, nor publish a state before the recorder subscribed (the states
  are volatile: a late subscriber gets the present, not the history).

Every publisher on ``tether/tension_command``, ``tether/state`` and ``tether/state_true``
is recorded, whatever its QoS: besides the primary subscription (reliable, transient-local
on the command, volatile on the states), a reliable volatile one (what the plant and the
controller subscribe with: every publisher that can reach them, delivered reliably once
matched; on the states the primary is that) and a best-effort volatile one (any other
publisher) listen on each; on a state topic, from the moment the graph shows a second
publisher on it (looked at every 0.25 s). The primary one is written as it arrives, in
order; what only the others hear is written once its hold is over
(:mod:`tether_hil.rig.merged_subscriptions`), so a message several deliver is written once, the
controller's commands (the plant's states) keep their order whatever the discovery, and a rogue
publisher's commands or states are in the bag for ``bag check`` to find. No ``/clock`` value
crashes the node (:func:`tether_rig.runtime.guard_time_source`).

Life cycle (:mod:`tether_rig.runtime`): the bag path is checked and every schema (message
definition) computed in the constructor, which opens the bag last, inside the runtime's
signal guard: a path it cannot write (an existing bag without ``overwrite``, a read-only or
missing parent, a file) exits 2 at start-up with one ERROR line, before anything is
written, and a signal during start-up lets the bag open and then finalises it. SIGINT,
SIGTERM and SIGHUP finalise the bag (a second signal does not interrupt that) and exit 0.
With ``overwrite`` an existing bag stays untouched until the new one is finalised: the new
one is written in :func:`tether_hil.rig.recorder_config.staging_dir` and swapped in by
:meth:`Recorder.close` in one rename (:func:`swap_in`), and only if it holds a state: a
stop before the first state keeps the old bag (a WARN line ``KEPT_MARK``), and a stop at
any moment leaves the old bag or a finalised new one (SIGKILL during the run: the old bag,
and the new one unfinalised in the staging folder, which a later recorder deletes only with
``discard_partial``).
A write that fails (a full disk, ``ulimit -f``) ends the recorder with status 5
(``EXIT_DISK_FULL``) and the line ``disk full: ...``. The bag's MCAP file is locked
(``flock``) from open to close, so ``bag recover`` refuses it while it is recorded.
SIGKILL loses at most the last ~0.5 s, see :mod:`tether_hil.bag`; ``tether-hil bag
recover`` then rewrites the bag.
"""
from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any, Callable, Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tether_controller.law import derive
from tether_controller.params import CONTROLLER_PARAMS, ControllerConfig
from tether_hil import bag
from tether_hil.bag.platform import platform_metadata
from tether_hil.bag.topics import bag_qos, schema_definition
from tether_hil.rig.merged_subscriptions import Witnessed
from tether_hil.rig.recorder_config import (RECORDER_PARAMS, RecorderConfig, check_partial,
                                            staging_dir, swap_in, writes_into)
from tether_rig import changes, messages
from tether_rig.errors import ConfigError, RunError
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE
from tether_rig.process import KEPT_MARK
from tether_rig.params import SHARED_PARAMS, ParamSpec, recorded_values
from tether_rig.runtime import declare_spec_parameters, guard_time_source, run_node

REMOTE_NODES = (PLANT_NODE, CONTROLLER_NODE)
PARAMETER_POLL_PERIOD_S = 0.05  # [s] wall clock
PARAMETER_WAIT_S = 5.0  # [s] wall clock: subscribe to the states without parameters after it
REQUEST_TIMEOUT_S = 5.0  # [s] wall clock: a parameter request not answered by then is resent
# Keep-last depth of the recording subscriptions: how far the recorder may fall behind the
# loop (a chunk compressed, a busy machine) before the oldest unread message is dropped.
# With 1,000 a 10^6-step lockstep run lost 1,210 states in 121 bursts; the memory is only
# taken while behind (~300 bytes a message).
SUBSCRIPTION_DEPTH = 100_000
SPECS: tuple[ParamSpec, ...] = SHARED_PARAMS + RECORDER_PARAMS


def own_parameters(node: Node) -> dict[str, Any]:
    """Every parameter of ``node`` as plain (JSON-able) values."""
    return {name: parameter_value_to_python(node.get_parameter(name).get_parameter_value())
            for name in sorted(node._parameters)}


def law_summary(controller_values: dict[str, Any]) -> dict:
    """The law the controller derives from these values (its full parameter set)."""
    values = recorded_values(controller_values, SHARED_PARAMS + CONTROLLER_PARAMS)
    return derive(ControllerConfig.from_values(values)).summary()


class ParameterFetch:
    """list_parameters then get_parameters of one remote node, polled: never blocks."""

    def __init__(self, node: Node, remote: str) -> None:
        self.remote = remote
        self.values: Optional[dict[str, Any]] = None
        self._node = node
        self._client = AsyncParameterClient(node, remote)
        self._names: Optional[list[str]] = None
        self._future = None
        self._sent = 0.0

    def step(self) -> None:
        """Advance by at most one request; ``values`` is set once both have answered."""
        if self.values is not None:
            return
        now = time.monotonic()
        if self._future is None:
            if self._client.services_are_ready():
                self._future = self._client.list_parameters()
                self._sent = now
            return
        if not self._future.done():
            if now - self._sent > REQUEST_TIMEOUT_S:
                self._node.get_logger().warning(
                    f'{self.remote}: no answer to a parameter request in '
                    f'{REQUEST_TIMEOUT_S:g} s; asking again')
                self._future.cancel()
                self._future, self._names = None, None
            return
        response, self._future = self._future.result(), None
        if self._names is None:
            self._names = sorted(response.result.names)
            self._future = self._client.get_parameters(self._names)
            self._sent = now
            return
        self.values = {name: parameter_value_to_python(value)
                       for name, value in zip(self._names, response.values)}


class LocalParameters:
    """The parameters of a node in this process, read directly (a :class:`ParameterFetch`
    that has answered at once)."""

    def __init__(self, node: Node) -> None:
        self.remote = node.get_name()
        self.values: Optional[dict[str, Any]] = own_parameters(node)

    def step(self) -> None:
        """Nothing to ask: the values are there."""


class Recorder(Node):
    """The recorder node; a subclass hosting a node of the rig in its process
    (:mod:`tether_hil.rig.inprocess`) names it in ``local`` (its parameters are read directly)
    and the topics it hands over as bytes in ``tapped`` (not subscribed: see :meth:`tap`)."""

    def __init__(self, local: tuple[Node, ...] = (), tapped: frozenset[str] = frozenset()
                 ) -> None:
        super().__init__(RECORDER_NODE)
        # the shared section is type-checked too, though this node only carries it
        self.config = RecorderConfig.from_values(declare_spec_parameters(self, SPECS))
        self.add_on_set_parameters_callback(self._refuse_changes)
        self._types = {self.resolve_topic_name(topic): msg_type
                       for topic, msg_type in messages.MESSAGE_TYPES.items()}
        self._type_names = {topic: messages.type_name(t) for topic, t in self._types.items()}
        self._definitions = {topic: schema_definition(t) for topic, t in self._types.items()}
        self._added: set[str] = set()  # topics in the bag so far
        self._recording: dict[str, Any] = {}
        self._tapped = frozenset(self.resolve_topic_name(t) for t in tapped)
        # published volatile by the rig (rig_qos): the states and /clock
        self._volatile = frozenset(self.resolve_topic_name(t) for t in messages.VOLATILE_TOPICS)
        here = {node.get_name(): node for node in local}
        self._fetches = [LocalParameters(here[remote]) if remote in here
                         else ParameterFetch(self, remote) for remote in REMOTE_NODES]
        self._parameters_written = False
        self._merged: list[Witnessed] = []  # the streams of the topics heard on every QoS
        self._unwitnessed: dict[str, Witnessed] = {}  # state topics heard on their own QoS
        # only, so far (see _witness_second_publishers)
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._plant_time_ns = 0  # the stamp of the latest state the plant sealed
        guard_time_source(self)
        self.target = Path(self.config.bag_path)
        self._staged = writes_into(self.target, self.config.overwrite) != self.target
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # runs while sim time stands
        self._deferred = self.resolve_topic_name(messages.STATE_TOPIC)
        self._started_at = time.monotonic()
        self._states_released = False
        self._subscribe_all()
        self._parameter_poll = self.create_timer(PARAMETER_POLL_PERIOD_S,
                                                 self._poll_parameters, clock=wall)
        self.create_timer(bag.DEFAULT_FLUSH_INTERVAL_S / 2.0, self._flush_if_due, clock=wall)
        self.writer = self._open_bag()  # last: nothing is written if anything above fails
        self.get_logger().info(f'recording into {self.writer.path}')

    def _refuse_changes(self, params: list) -> SetParametersResult:
        """Every run-time change is refused: the recorder reads its parameters at start-up,
        and the bag records them as they were then."""
        names = [p.name for p in params if p.value != self.get_parameter_or(p.name).value]
        if not names:
            return SetParametersResult(successful=True)
        reason = changes.FROZEN_REASON if self.get_parameter_or(
            changes.FREEZE_PARAMETER).value is True else (
            f'restart the recorder to change {", ".join(names)}: it reads its parameters at '
            'start-up only')
        self.get_logger().warning(f'parameter change refused: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    def _open_bag(self) -> bag.BagWriter:
        """The bag, at ``bag_path`` or (replacing a bag) in its staging folder; ConfigError
        if it cannot be written."""
        try:
            bag.check_target(self.target, self.config.overwrite)
            if not self._staged:
                return bag.BagWriter(self.target, [], metadata={})
            staged = staging_dir(self.target)
            check_partial(self.target, self.config.discard_partial, '-p discard_partial:=true')
            bag.check_target(staged, True)  # a staging folder left by a killed recorder
            shutil.rmtree(staged.parent, ignore_errors=True)
            return bag.BagWriter(staged, [], metadata={}, overwrite=True)
        except OSError as err:
            raise ConfigError(f'bag_path = {str(self.target)!r}: cannot write the bag there '
                              f'({err.strerror or err})') from None
        except ValueError as err:
            raise ConfigError(f'bag_path = {str(self.target)!r}: {err}') from None

    def _flush_if_due(self) -> None:
        self._witness_second_publishers()
        for merged in self._merged:
            merged.release()
        self.writer.flush_if_due()

    def _subscribe_all(self) -> None:
        """Subscribe to every rig topic but ``tether/state`` (see the module docstring) at
        once, so nothing published after start is missed."""
        for topic in self._types:
            if topic != self._deferred and topic not in self._tapped:
                self._subscribe(topic)

    def _subscribe(self, topic: str) -> None:
        """The states and the command are requested as the rig offers them (reliable; the
        command transient-local, so its first messages survive a match that completes after
        the loop started; the states volatile, :func:`tether_rig.messages.rig_qos`: the
        plant holds its first state until this node subscribes to both).
        /clock is requested best effort and volatile, which matches any clock publisher
        (simulators often publish it best effort; the states carry the same times),
        /diagnostics reliable and volatile. A topic joins the bag with its first message,
        when its publishers' offered QoS and type hash are known."""
        witnessed = {self.resolve_topic_name(t) for t in (
            messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC, messages.COMMAND_TOPIC,
            messages.PARAMETER_CHANGES_TOPIC)}
        clock = topic == self.resolve_topic_name(messages.CLOCK_TOPIC)
        request = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                             reliability=ReliabilityPolicy.BEST_EFFORT if clock
                             else ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE
                             if topic in self._volatile or topic not in witnessed
                             else DurabilityPolicy.TRANSIENT_LOCAL)
        write = self._writer_for(topic)
        if topic not in witnessed:
            self._recording[topic] = self.create_subscription(
                self._types[topic], topic, write, request, raw=True)
            return
        merged = Witnessed(write)
        self._merged.append(merged)
        self._recording[topic] = [self.create_subscription(
            self._types[topic], topic, merged.primary, request, raw=True)]
        if topic in {self.resolve_topic_name(t) for t in (  # more than one publisher each
                messages.COMMAND_TOPIC, messages.PARAMETER_CHANGES_TOPIC)}:
            self._add_witnesses(topic, merged)
        else:
            self._unwitnessed[topic] = merged

    def _add_witnesses(self, topic: str, merged: Witnessed) -> None:
        """The subscriptions that hear ``topic`` on every QoS besides the primary one:
        reliable volatile (not on a volatile topic: the primary is that) and best-effort
        volatile, feeding ``merged``."""
        self._recording[topic] += [self.create_subscription(
            self._types[topic], topic, merged.witness, QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                reliability=reliability, durability=DurabilityPolicy.VOLATILE), raw=True)
            for reliability in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT)
            if not (topic in self._volatile and reliability == ReliabilityPolicy.RELIABLE)]

    def _witness_second_publishers(self) -> None:
        """A state topic is heard on every QoS once the graph shows a publisher on it besides
        the plant's one (and the plant's first state is in: the witnesses would count among
        its ``wait_for_subscribers``). Not before: twice the deliveries of every state would
        slow the recorder, and the loop with it."""
        if self._deferred not in self._added:
            return
        for topic, merged in list(self._unwitnessed.items()):
            if self.count_publishers(topic) > 1:
                del self._unwitnessed[topic]
                self._add_witnesses(topic, merged)
                self.get_logger().warning(
                    f'{self.count_publishers(topic)} publishers on {topic}: recording it on '
                    'every QoS (the plant publishes it alone)')

    def _add_topic(self, topic: str) -> None:
        expected = self._type_names[topic]
        infos = [i for i in self.get_publishers_info_by_topic(topic)
                 if i.topic_type == expected]
        hashes = sorted({str(i.topic_type_hash) for i in infos})
        if len(hashes) > 1:
            raise RunError(f'{topic}: publishers disagree on the type hash: {hashes}')
        self.writer.add_topic(bag.TopicSpec(
            name=topic, type_name=expected,
            definition=self._definitions[topic],
            qos_yaml=bag.qos_yaml([bag_qos(i.qos_profile) for i in infos]
                                  or [bag_qos(messages.rig_qos())]),
            type_hash=hashes[0] if hashes else ''))
        self.get_logger().info(f'recording {topic} ({len(infos)} publisher(s))')

    def log_time_ns(self) -> int:
        """Log time of a message received now: under use_sim_time the simulation time of
        the plant's latest sealed state (never /clock, which any node can publish), else
        the node clock (wall time)."""
        return self._plant_time_ns if self._sim_time else self.get_clock().now().nanoseconds

    def _follow_plant(self, data: bytes) -> None:
        """Under use_sim_time: a state the plant sealed (with the plant's recorded token,
        else this node's) moves the log time forward to its stamp."""
        if not self._sim_time:
            return
        fields = messages.state_cdr_fields(data)
        if fields is None or fields[0] <= self._plant_time_ns:
            return  # not laid out as a state, or not later: nothing to verify
        plant = next(f for f in self._fetches if f.remote == PLANT_NODE).values or {}
        token = plant.get('pairing_token', self.get_parameter('pairing_token').value)
        if messages.fields_sealed(fields, str(token), self._deferred):
            self._plant_time_ns = fields[0]

    def _writer_for(self, topic: str) -> Callable[[bytes, dict], None]:
        def write(data: bytes, info: dict) -> None:
            if topic == self._deferred:
                self._follow_plant(data)
            self.record(topic, data, self.log_time_ns(), info['source_timestamp'])
        return write

    def record(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Write one message (the topic joins the bag with its first); every message of the
        bag is written here, a ``tapped`` topic's by the subclass."""
        if topic not in self._added:
            self._add_topic(topic)
            self._added.add(topic)
        self.writer.write(topic, data, log_time_ns, publish_time_ns)

    def _poll_parameters(self) -> None:
        for fetch in self._fetches:
            fetch.step()
        if all(f.values is not None for f in self._fetches):
            self._parameter_poll.cancel()
            self._write_parameters()
            self._release_states()
        elif self._states_released:
            return
        elif self._external_controller():
            self.get_logger().info('the plant is driven by an external controller: recording '
                                   f'{self._deferred} without waiting for its parameters '
                                   f'({CONTROLLER_NODE}\'s, if it declares them, are recorded '
                                   'when they come)')
            self._release_states()
        elif time.monotonic() - self._started_at > PARAMETER_WAIT_S:
            missing = ', '.join(f.remote for f in self._fetches if f.values is None)
            self.get_logger().warning(f'no parameters from {missing} after '
                                      f'{PARAMETER_WAIT_S:g} s; recording '
                                      f'{self._deferred} without waiting for them')
            self._release_states()

    def _external_controller(self) -> bool:
        """The plant's parameters are in and say ``controller: external``."""
        plant = next(f for f in self._fetches if f.remote == PLANT_NODE)
        return plant.values is not None and plant.values.get('controller') == 'external'

    def _release_states(self) -> None:
        """The parameters are in (or waited for long enough): let the states come."""
        if not self._states_released:
            self._states_released = True
            self.states_released()

    def states_released(self) -> None:
        """Subscribe to ``tether/state`` (once), unless it is tapped."""
        if self._deferred not in self._tapped:
            self._subscribe(self._deferred)

    def _write_parameters(self) -> None:
        """The tether_hil.parameters, tether_hil.platform (this machine) and tether_hil.law
        records, from what was fetched."""
        self._parameters_written = True
        sections = {f.remote: f.values for f in self._fetches if f.values is not None}
        missing = [f.remote for f in self._fetches if f.values is None]
        if missing:
            self.get_logger().warning(f'no parameters from {", ".join(missing)} (not up?); '
                                      'the bag records only the others')
        sections[RECORDER_NODE] = own_parameters(self)
        self.writer.add_metadata(bag.PARAMETERS_RECORD, bag.parameters_metadata(sections))
        self.writer.add_metadata(bag.PLATFORM_RECORD, platform_metadata())
        if CONTROLLER_NODE not in sections:
            self.get_logger().warning('no controller parameters: the bag has no law record')
            return
        try:
            summary = law_summary(sections[CONTROLLER_NODE])
        except ValueError as err:
            self.get_logger().error(f'the controller\'s parameters give no law ({err}); '
                                    'the bag has no law record')
            return
        self.writer.add_metadata(bag.LAW_RECORD, bag.law_metadata(summary))
        self.get_logger().info('recorded the parameters and the law')

    def close(self) -> None:
        """Write the parameter records if still pending, finalise the bag and, if it
        replaces one, swap it in (the old one is removed only then)."""
        if not self._parameters_written:
            self._write_parameters()
        for merged in self._merged:
            merged.release(everything=True)
        self.writer.close()
        counts = ', '.join(f'{t} {n}' for t, n in sorted(self.writer.message_counts.items()))
        if self._staged and not self.writer.message_counts.get(self._deferred):
            shutil.rmtree(self.writer.directory.parent)
            self.get_logger().warning(f'{KEPT_MARK}{self.target}: the new one holds no state '
                                      f'({counts or "no topics"}), discarded')
            return
        if self._staged:
            swap_in(self.writer.directory, self.target)
            shutil.rmtree(self.writer.directory.parent)  # the old bag, now in the staging folder
        self.get_logger().info(f'bag {self.target} closed: {counts or "no topics"}')


def main(args: Optional[list[str]] = None) -> None:
    run_node(Recorder, RECORDER_NODE, args, finalise=Recorder.close)


if __name__ == '__main__':
    main()
