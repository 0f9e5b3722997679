"""The node runtime shared by the plant, the controller and the recorder.

Parameters: :func:`declare_spec_parameters` declares a spec table
(:mod:`tether_rig.params`) with rclpy's type checks off and refuses overrides nobody
declares; the values are checked by the table's own coercion (``resolve``).

Life cycle (:func:`run_node`):

* the stop signals (SIGINT, SIGTERM, SIGHUP) are caught by this module, not by rclpy (whose
  handler shuts the context down from another thread, so the last log lines and the bag's
  finalisation raced a dead context: ``Failed to publish log message to rosout``). The first
  one asks for a clean stop; later ones, during finalisation, are ignored, so a
  process-group SIGINT (it reaches a node and its parent, which forwards it) or a repeated
  Ctrl-C never interrupts it. "First" is the first to arrive: Python runs its handlers in
  signal-number order (SIGHUP before SIGINT before SIGTERM) when several arrive while the
  main thread waits in rcl, so the guard reads the arrival order from the wakeup fd that
  the interpreter's C handler writes each signal number to. A supervisor
  (:mod:`tether_hil.rig.supervisor`) may start the node with these signals blocked; they
  are unblocked here, once the handlers are in, so a signal during the imports waits for
  them instead of raising KeyboardInterrupt;
* the node is built and spun inside that guard, so a signal during start-up lets the
  constructor finish (the recorder's bag is opened there) and then stops it cleanly; a
  signal the console script kept during the imports (:mod:`tether_rig.entry`) counts as
  one received here;
* with ``TETHER_HIL_PARENT_PID`` in the environment (the supervisor sets it; a plain
  ``ros2 run`` does not) the node stops cleanly when that parent is gone: PR_SET_PDEATHSIG
  sends it SIGTERM, and the stop check also compares ``os.getppid()``, which covers a parent
  that died before the prctl;
* SIGXFSZ (a file size limit, ``ulimit -f``) is ignored, so a write beyond it fails with
  EFBIG like a full disk (ENOSPC) instead of killing the node without a word.

The loop's nodes are :class:`RigNode`: their endpoints carry no QoS event handlers, and
:meth:`RigNode.qos_conflicts` finds the incompatibilities those handlers would have warned
of, on the graph, once a second.

Exit status (:mod:`tether_rig.process`): ``EXIT_OK`` (0) clean stop, ``EXIT_FAILURE`` (1)
a node's own failure (the plant's unphysical state, raised as ``NodeStopped(1)``),
``EXIT_CONFIG`` (2) parameters it cannot run with (one ERROR line), ``EXIT_CRASH`` (3)
anything else: the traceback, then one last ERROR line ``crashed: ...``, which a supervisor
quotes; ``EXIT_DISK_FULL`` (5) a write that failed with EFBIG/ENOSPC (the line ``disk full:
...``, if the log, perhaps on the same disk, still takes it).
"""
from __future__ import annotations

import ctypes
import errno
import math
import os
import signal
import sys
import time
import traceback
from typing import Any, Callable, Iterable, Optional, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from tether_rig import changes, messages
from tether_rig.entry import early_stop_signal
from tether_rig.errors import ConfigError
from tether_rig.params import (ParamSpec, check_params_file, coerce, is_client_parameter,
                               params_file_arguments, resolve)
from tether_rig.sections import GLOBAL_TOPICS, stray_line, stray_sections
from tether_rig.process import (CRASH_MARK, DISK_FULL_MARK, EXIT_CONFIG, EXIT_CRASH,
                                EXIT_DISK_FULL, EXIT_FAILURE, EXIT_OK, PARENT_PID_ENV,
                                STOP_SIGNALS)

# The sections of each --params-file of this node's command line (run_node), for the
# namespace check of declare_spec_parameters
_PARAMS_FILES: dict[str, list[str]] = {}
STOP_CHECK_S = 0.1  # [s] the longest a requested stop or a lost parent waits to be noticed
DISK_FULL = (errno.EFBIG, errno.ENOSPC)
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'  # what the graph says before a node's name is discovered
CLOCK_WARN_S = 2.0  # [s] the longest a node is quiet about /clock messages it ignores
FOREIGN_WARN_S = 2.0  # [s] ... and about foreign messages it refuses (warn_foreign)


def guard_time_source(node: Node) -> None:
    """No /clock value can crash ``node``: rclpy's time source turns each /clock message
    into a ``Time``, which raises (ValueError: ``sec`` < 0) in the executor's callback and
    so ended the node with a traceback. Such a message is ignored, with a warning every
    ``CLOCK_WARN_S``; any other value sets the node's ROS time as before (a node of the
    rig reads its timing from the plant's stamps, never from /clock). Covers the /clock
    subscription of ``use_sim_time`` now and after a later switch."""
    source = node._time_source  # rclpy keeps it private; its callback is the only way in
    original = source.clock_callback

    def on_clock(msg: Any) -> None:
        try:
            original(msg)
        except (ValueError, OverflowError) as err:
            node.get_logger().warning(
                f'ignoring a /clock message of {msg.clock.sec} s {msg.clock.nanosec} ns '
                f'({err}): not a time', throttle_duration_sec=CLOCK_WARN_S)

    source.clock_callback = on_clock
    if source._clock_sub is not None:
        source._clock_sub.callback = on_clock


class RigNode(Node):
    """A node of the lockstep loop (plant, controller): no QoS event handlers.

    rclpy gives every publisher and subscription (rclpy's own ``/parameter_events`` and the
    time source's ``/clock`` too) default handlers for incompatible QoS and types, each a
    waitable that the executor walks on each of its two wait-set builds per message
    (``bench/FINDINGS.md``: without them the loop runs ~20 % faster, each node ~20 % less
    CPU per step). :meth:`qos_conflicts` finds the same incompatibilities on the graph;
    :meth:`check_qos`, called once a second by the node, logs a change at WARN and keeps
    them for /diagnostics (:meth:`qos_values`).
    """

    conflicts: tuple[str, ...] = ()
    _foreign_logged_at = -math.inf  # when warn_foreign last logged (monotonic [s])
    _pending_change: Any = None  # what the accepted set in progress applies (post_set)

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        guard_time_source(self)

    def check_then_apply(self, check: Callable[[list[Parameter]], Any],
                         apply: Callable[[Any], None], kept: str,
                         specs: Sequence[ParamSpec]) -> None:
        """Validate each parameter set in on_set, apply it in post_set (ros2/demos
        ``set_parameters_callback.py``): rclpy stores the values only once every on_set
        callback accepts, so a refused set changes nothing.

        Each value a set changes (compared as ``specs`` read them: unset is the default)
        is first held to the rig's rules
        (:func:`tether_rig.changes.refusal`: ``freeze_parameters``, the clock); then
        ``check(params)`` returns what ``apply`` takes (None: nothing to apply) or raises
        ConfigError with the reason, which refuses the set and is logged at WARN as
        ``parameter change refused, {kept}: {reason}``. ``apply`` runs after rclpy has
        stored the accepted values, then :meth:`changes_taken` with each (name, old, new)
        and the wall time [ns, system clock] it was taken.
        """
        self.change_pub = self.create_publisher(String, messages.PARAMETER_CHANGES_TOPIC,
                                                messages.rig_qos())

        def on_set(params: list[Parameter]) -> SetParametersResult:
            self._pending_change = None
            try:
                changed = self.changed_values(params, specs)
                frozen = self.get_parameter_or(changes.FREEZE_PARAMETER).value is True
                for name, old, new in changed:
                    reason = changes.refusal(name, old, new, frozen)
                    if reason is not None:
                        raise ConfigError(reason)
                change = check(params)
            except ConfigError as err:
                self.get_logger().warning(f'parameter change refused, {kept}: {err}')
                return rejected(str(err))
            self._pending_change = (change, changed)
            return SetParametersResult(successful=True)

        def post_set(params: list[Parameter]) -> None:
            pending, self._pending_change = self._pending_change, None
            if pending is None:
                return
            change, changed = pending
            if change is not None:
                apply(change)
            if changed:
                self.changes_taken(changed, time.time_ns())

        self.add_on_set_parameters_callback(on_set)
        self.add_post_set_parameters_callback(post_set)

    def changed_values(self, params: list[Parameter], specs: Sequence[ParamSpec]
                       ) -> list[tuple[str, Any, Any]]:
        """(name, old, new) of each value ``params`` would change (JSON-able values, as
        ``specs`` read them; a value they refuse as it is: the node's check names it)."""
        by_name = {spec.name: spec for spec in specs}
        out = []
        for p in params:
            old, new = self.get_parameter_or(p.name).value, p.value
            if p.name in by_name:
                try:
                    old, new = coerce(by_name[p.name], old), coerce(by_name[p.name], new)
                except ConfigError:
                    pass
            old, new = changes.plain(old), changes.plain(new)
            if new != old:
                out.append((p.name, old, new))
        return out

    def changes_taken(self, changed: list[tuple[str, Any, Any]], wall_ns: int) -> None:
        """An accepted set changed these values at ``wall_ns``: record them (the node says
        from which state)."""

    def publish_change(self, name: str, old: Any, new: Any, wall_ns: int, stamp_ns: int,
                       step: Optional[int], law: Optional[dict] = None) -> None:
        """One record on ``tether/parameter_changes`` (:mod:`tether_rig.changes`)."""
        text = changes.record(self.get_name(), name, old, new, stamp_ns, step, wall_ns,
                              self.get_parameter_or('pairing_token').value or '', law)
        self.change_pub.publish(messages.change_msg(text))
        self.get_logger().info(f'parameter {name}: {old!r} -> {new!r} from t = '
                               f'{stamp_ns / messages.NS_PER_S:g} s'
                               + ('' if step is None else f' (step {step})'))

    def check_qos(self) -> None:
        found = tuple(self.qos_conflicts())
        if found != self.conflicts:
            if found:
                self.get_logger().warning(
                    f'{len(found)} endpoint(s) on the graph cannot talk to this node, no '
                    'messages pass between them: ' + '; '.join(found))
            else:
                self.get_logger().info('no QoS or type conflicts on the graph any more')
        self.conflicts = found

    def qos_values(self) -> dict[str, object]:
        """Diagnostic values: ``qos_conflicts`` (a count) and the first one."""
        return {'qos_conflicts': len(self.conflicts),
                'qos_conflict': self.conflicts[0] if self.conflicts else 'none'}

    def publisher_names(self, topic: str) -> list[str]:
        """The publishers on ``topic`` from the graph, one ``/ns/node`` each."""
        return sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                      if i.node_name != UNKNOWN_NODE else '(a node not named yet)'
                      for i in self.get_publishers_info_by_topic(topic))

    def warn_foreign(self, topic: str, refusal: str) -> None:
        """Log ``refusal`` (of a message on ``topic`` its sender did not seal) with the
        publishers on ``topic``, at most every ``FOREIGN_WARN_S``: a flood logs little."""
        now = time.monotonic()
        if now - self._foreign_logged_at < FOREIGN_WARN_S:
            return
        self._foreign_logged_at = now
        names = self.publisher_names(topic)
        self.get_logger().warning(f'{refusal}; {len(names)} publisher(s) on {topic}: '
                                  f'{", ".join(names) or "none"}')

    def create_publisher(self, *args: Any, **kwargs: Any):
        kwargs.setdefault('event_callbacks', PublisherEventCallbacks(use_default_callbacks=False))
        return super().create_publisher(*args, **kwargs)

    def create_subscription(self, *args: Any, **kwargs: Any):
        kwargs.setdefault('event_callbacks',
                          SubscriptionEventCallbacks(use_default_callbacks=False))
        return super().create_subscription(*args, **kwargs)

    def qos_conflicts(self) -> list[str]:
        """One line per peer endpoint that cannot talk to one of this node's (incompatible
        QoS or another message type): the topic, the peer's node and the reason. Both
        profiles come from the graph (an endpoint's own profile says 0 where the graph
        says infinite)."""
        me = (self.get_namespace(), self.get_name())
        found = []
        for topic in sorted({e.topic_name for e in (*self.publishers, *self.subscriptions)}):
            pubs = self.get_publishers_info_by_topic(topic)
            subs = self.get_subscriptions_info_by_topic(topic)
            for writer in pubs:
                for reader in subs:
                    mine = [e for e in (writer, reader) if (e.node_namespace, e.node_name) == me]
                    if len(mine) != 1:
                        continue  # not ours, or both ours
                    peer = reader if mine[0] is writer else writer
                    role = 'subscriber' if peer is reader else 'publisher'
                    compatible, reason = qos_check_compatible(writer.qos_profile,
                                                              reader.qos_profile)
                    if peer.topic_type != mine[0].topic_type:
                        reason = f'type {peer.topic_type}, not {mine[0].topic_type}'
                    elif compatible != QoSCompatibility.ERROR:
                        continue
                    who = f'{peer.node_namespace.rstrip("/")}/{peer.node_name}'
                    why = '; '.join(part.strip().removeprefix('ERROR: ')
                                    for part in reason.split(';') if part.strip())
                    found.append(f'{topic}: {role} {who}: {why}')
        return sorted(set(found))


class NodeStopped(Exception):
    """Raised from a callback to end ``spin``; ``code`` becomes the exit status."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def declare_spec_parameters(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare ``specs`` and return their values, checked by :func:`spec_values`.

    Types are checked by ``resolve``, not by rclpy (``dynamic_typing``), so a YAML ``2`` is
    accepted for a float and errors read like the offline tools'. Raises ConfigError, also
    for an override (params file, ``-p``) that no spec declares.
    """
    def descriptor(spec: ParamSpec) -> ParameterDescriptor:
        return ParameterDescriptor(description=spec.description, dynamic_typing=True)

    for spec in specs:
        node.declare_parameter(spec.name, spec.default, descriptor(spec))

    def keep_declared(params: list[Parameter]) -> None:
        # A NOT_SET value (``ros2 param load`` of a ``null``) means unset, but rclpy then
        # undeclares the parameter: declare it again, unset, so that it can be set later.
        for spec in specs:
            if any(p.name == spec.name for p in params) and not node.has_parameter(spec.name):
                node.declare_parameter(spec.name, None, descriptor(spec), ignore_override=True)

    node.add_post_set_parameters_callback(keep_declared)
    check_namespace_sections(node)
    # rclpy silently drops overrides that no one declares; the private _parameter_overrides
    # is the only way to see them, so a misspelt name fails here.
    unknown = sorted(name for name in node._parameter_overrides
                     if not node.has_parameter(name) and not is_client_parameter(name))
    if unknown:
        raise ConfigError(f'node {node.get_name()}: unknown parameter(s) {", ".join(unknown)}; '
                          f'known: {", ".join(sorted(s.name for s in specs))}')
    return spec_values(node, specs)


def check_namespace_sections(node: Node) -> None:
    """ConfigError if a params file of this node has a section for it that does not reach
    it, and none that does (``tether_plant:`` for ``/sat1/tether_plant``: it would run on
    built-in values); a WARN if the node is in a namespace but ``/clock`` or
    ``/diagnostics`` is not remapped into it (two rigs would share them)."""
    fqn = node.get_fully_qualified_name()
    for path, names in _PARAMS_FILES.items():
        stray = stray_sections(names, node.get_name(), fqn)
        if stray:
            raise ConfigError(stray_line(f'params file {path!r}', stray[0], fqn))
    if node.get_namespace() != '/':
        shared = [t for t in GLOBAL_TOPICS if node.resolve_topic_name(t) == t]
        if shared:
            node.get_logger().warning(
                f'namespace {node.get_namespace()}, but {" and ".join(shared)} stay global: '
                'another rig in this domain would share them; add '
                + ' '.join(f'-r {t}:={t[1:]}' for t in shared))


def spec_values(node: Node, specs: Sequence[ParamSpec],
                changes: Iterable[Parameter] = ()) -> dict[str, Any]:
    """The node's current values of ``specs`` with ``changes`` applied, coerced and checked.

    An unset value (NOT_SET, or ``null`` from a params file) reads as the default: None for
    an optional parameter (``tether_rig.params.coerce``).
    """
    current = {s.name: node.get_parameter_or(s.name).value for s in specs}
    current.update({p.name: p.value for p in changes if p.name in current})
    return resolve(specs, current, f'node {node.get_name()}')


def rejected(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


class StopGuard:
    """The stop signals as a request: the first one to arrive is kept in ``signum``, later
    ones are ignored; ``parent`` is the PID whose end also asks for a stop (None: not
    watched). Main thread only (``signal.set_wakeup_fd``)."""

    def __init__(self) -> None:
        self.signum: Optional[int] = None
        self.parent: Optional[int] = None
        self._arrived: Optional[int] = None  # read end of the wakeup fd: signal numbers

    def install(self) -> None:
        for signum in STOP_SIGNALS:
            signal.signal(signum, self._on_signal)
        if self.signum is None:  # kept by the console script during the imports
            self.signum = early_stop_signal()
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        self._arrived, write = os.pipe2(os.O_NONBLOCK | os.O_CLOEXEC)
        signal.set_wakeup_fd(write, warn_on_full_buffer=False)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        self.parent = parent_to_follow()

    def _on_signal(self, signum: int, frame: object) -> None:
        if self.signum is None:
            try:
                arrived = os.read(self._arrived, 64)
            except BlockingIOError:
                arrived = b''
            stops = [s for s in arrived if s in STOP_SIGNALS]
            self.signum = stops[0] if stops else signum

    def reason(self) -> Optional[str]:
        """Why the node should stop now, or None."""
        if self.signum is not None:
            return f'{signal.Signals(self.signum).name} received'
        if self.parent is not None and os.getppid() != self.parent:
            return f'parent process {self.parent} is gone'
        return None


def parent_to_follow() -> Optional[int]:
    """The PID in ``PARENT_PID_ENV``, after asking the kernel for SIGTERM when it dies."""
    text = os.environ.get(PARENT_PID_ENV)
    if not text:
        return None
    try:
        parent = int(text)
    except ValueError:
        raise ConfigError(f'{PARENT_PID_ENV} = {text!r}: must be a process id') from None
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), 'prctl(PR_SET_PDEATHSIG) failed')
    return parent


class StopRequested(Exception):
    """Raised by the stop check (a timer callback) to end ``spin``."""


def spin_until_stopped(node: Node, executor: SingleThreadedExecutor, guard: StopGuard
                       ) -> Optional[str]:
    """Spin until a stop is asked for (the reason) or the context ends (None).

    A steady-clock timer checks ``guard`` every ``STOP_CHECK_S``: it wakes the executor's
    wait, so Python runs the signal handler, and ends ``spin`` from its callback. (A
    ``spin_once`` timeout would do the same at the cost of a timer made for every wait.)
    """
    def check() -> None:
        reason = guard.reason()
        if reason is not None:
            raise StopRequested(reason)
    timer = node.create_timer(STOP_CHECK_S, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
    try:
        check()  # asked for during start-up
        executor.spin()
    except StopRequested as stop:
        return str(stop)
    finally:
        node.destroy_timer(timer)
    return None


def crash_line(err: BaseException) -> str:
    """The last log line of a crashed node: what a supervisor quotes as the cause."""
    if isinstance(err, OSError) and err.errno in DISK_FULL:
        return f'{DISK_FULL_MARK}{err}'
    return f'{CRASH_MARK}{type(err).__name__}: {err}'


def run_node(make_node: Callable[[], Node], name: str, args: Optional[list[str]] = None,
             finalise: Optional[Callable[[Any], None]] = None) -> None:
    """Build ``make_node()`` and spin it until a stop; exit with the status above.

    ``finalise(node)`` runs once the node was built, whatever ends the spin (a stop, an
    exception, ``NodeStopped``), while the context is still up: its log lines still reach
    /rosout. A ConfigError (also rcl refusing the arguments or the params file) is logged as
    one line and exits with ``EXIT_CONFIG``.
    """
    guard = StopGuard()
    logger = get_logger(name)
    node = None
    code = EXIT_OK
    try:
        guard.install()
        for path in params_file_arguments(sys.argv if args is None else args):
            # the tools' bounds (size, depth), before rcl reads it
            _PARAMS_FILES[path] = check_params_file(path)
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except _rclpy.RCLError as err:  # rcl could not parse the arguments or params file
            raise ConfigError('cannot start: ' + ' '.join(str(err).split())) from None
        node = make_node()
        logger = node.get_logger()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            reason = spin_until_stopped(node, executor, guard)
            if reason is not None:
                logger.info(f'stopping: {reason}')
        finally:
            if finalise is not None:
                finalise(node)
    except ExternalShutdownException:
        pass
    except ConfigError as err:
        logger.error(f'invalid parameters: {err}')
        code = EXIT_CONFIG
    except NodeStopped as stop:
        code = stop.code
    except Exception as err:  # a crash: the traceback, then one line that names the cause
        code = EXIT_DISK_FULL if isinstance(err, OSError) and err.errno in DISK_FULL \
            else EXIT_CRASH
        try:  # the log may be on the full disk: the status says it all the same
            traceback.print_exc()
            sys.stderr.flush()
            logger.error(crash_line(err))
        except OSError:
            pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        # From here on a stop signal is ignored, not handled: Python restores the default
        # action (death by the signal) of its handled signals when the interpreter ends.
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN)
    settle_streams()
    if code:
        raise SystemExit(code)


def settle_streams() -> None:
    """Flush stdout and stderr now; one that cannot take it (a log on a full disk) is set
    aside, or Python's own flush at exit would fail and turn the exit status into 120."""
    for name in ('stdout', 'stderr'):
        try:
            getattr(sys, name).flush()
        except OSError:
            setattr(sys, name, open(os.devnull, 'w'))


__all__ = ['EXIT_OK', 'EXIT_FAILURE', 'EXIT_CONFIG', 'EXIT_CRASH', 'EXIT_DISK_FULL',
           'STOP_SIGNALS', 'PARENT_PID_ENV', 'NodeStopped', 'declare_spec_parameters',
           'spec_values', 'rejected', 'run_node', 'crash_line', 'guard_time_source']
