"""The one place that converts ROS messages to and from plain arrays (and bytes).

Topics and their types (the wire contract of the rig):

=========================== ================================= ===============================
topic                       type                              content
=========================== ================================= ===============================
``tether/state``            sensor_msgs/msg/JointState        the measured state (sensor
                                                              faults applied): names phi,
                                                              theta, length; position (phi,
                                                              theta, l), velocity (omega_phi,
                                                              omega_theta, v), effort (0, 0,
                                                              applied T); header.stamp =
                                                              simulation time; frame_id =
                                                              ':' + the plant's seal
                                                              (tether_rig.pairing)
``tether/state_true``       sensor_msgs/msg/JointState        the true state, laid out the
                                                              same; effort (0, requested T,
                                                              applied T): requested = what
                                                              entered the plant's command path
                                                              (the command or the fail-safe);
                                                              realtime: frame_id = the stamp
                                                              [ns, decimal] of the command
                                                              requested, 'none' for the
                                                              nominal tension (no command),
                                                              then ':' + the seal
``tether/tension_command``  sensor_msgs/msg/JointState        name length, effort (T [N]);
                                                              stamp = the state it was
                                                              computed from;
                                                              frame_id = the controller's
                                                              seal (tether_rig.pairing)
``tether/parameter_changes`` std_msgs/msg/String               one run-time parameter change
                                                              per message, a JSON object
                                                              (tether_rig.changes)
``/diagnostics``            diagnostic_msgs/msg/DiagnosticArray
``/clock``                  rosgraph_msgs/msg/Clock
``tether/markers``          visualization_msgs/msg/MarkerArray the view (present.scene) in
                                                              frame ``orbital`` [km]; stamp =
                                                              the shown state's
``tether/view_signals``     sensor_msgs/msg/JointState        the view's plot signals
                                                              (``VIEW_SIGNALS``) in position;
                                                              stamp = the shown state's
=========================== ================================= ===============================
"""
from __future__ import annotations

import math
import struct
from pathlib import Path
from typing import Iterable, Mapping, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from tether_rig import pairing
from tether_rig.errors import ConfigError, RunError
from tether_rig.names import NO_COMMAND, STATE_NAMES
from tether_rig.shapes import Shape

STATE_TOPIC = 'tether/state'
STATE_TRUE_TOPIC = 'tether/state_true'
COMMAND_TOPIC = 'tether/tension_command'
PARAMETER_CHANGES_TOPIC = 'tether/parameter_changes'
DIAGNOSTICS_TOPIC = '/diagnostics'
CLOCK_TOPIC = '/clock'
MARKERS_TOPIC = 'tether/markers'
VIEW_SIGNALS_TOPIC = 'tether/view_signals'
# The view's plot signals, joint names of tether/view_signals (values in position): phi
# [rad], theta - theta_eq [rad], l - l* [m], the tension magnitude -T applied [N] and the
# band's limits tension_min, tension_max [N].
VIEW_SIGNALS = ('phi', 'theta_offset', 'length_error', 'tension', 'tension_min',
                'tension_max')

STATE_JOINTS = ('phi', 'theta', 'length')  # position/velocity pairs: (phi, omega_phi), ...
COMMAND_JOINT = 'length'
NS_PER_S = 1_000_000_000
RIG_QOS_DEPTH = 2000  # messages; ~1 s of a lockstep run, see rig_qos()
# published volatile: a late subscriber gets the present (rig_qos); names without the
# leading '/'
VOLATILE_TOPICS = frozenset(t.lstrip('/') for t in (STATE_TOPIC, STATE_TRUE_TOPIC, CLOCK_TOPIC))
VIEW_QOS_DEPTH = 10  # a viewer wants the latest, not a history; see view_qos()

MESSAGE_TYPES = {
    STATE_TOPIC: JointState,
    STATE_TRUE_TOPIC: JointState,
    COMMAND_TOPIC: JointState,
    PARAMETER_CHANGES_TOPIC: String,
    DIAGNOSTICS_TOPIC: DiagnosticArray,
    CLOCK_TOPIC: Clock,
    MARKERS_TOPIC: MarkerArray,
    VIEW_SIGNALS_TOPIC: JointState,
}


def message_type(topic: str):
    """The message class of a rig topic, relative (``tether/state``) or fully qualified."""
    name = topic.lstrip('/')
    for known, msg_type in MESSAGE_TYPES.items():
        if known.lstrip('/') == name:
            return msg_type
    raise ConfigError(f'{topic!r} is not a topic of the rig ({", ".join(MESSAGE_TYPES)})')


LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
          'ERROR': DiagnosticStatus.ERROR, 'STALE': DiagnosticStatus.STALE}


def ns_to_stamp(stamp_ns: int) -> Time:
    if stamp_ns < 0:
        raise ConfigError(f'stamp_ns = {stamp_ns}: negative times are not representable')
    return Time(sec=stamp_ns // NS_PER_S, nanosec=stamp_ns % NS_PER_S)


def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def state_to_msg(state: Iterable[float], stamp_ns: int, applied_tension: float,
                 requested_tension: float = 0.0,
                 command_stamp_ns: Optional[int] = None) -> JointState:
    """A state message; ``requested_tension`` goes in effort[1] (``tether/state_true``),
    ``command_stamp_ns`` (realtime: the requested command's stamp, or ``NO_COMMAND``) in
    ``header.frame_id`` as a decimal number (``none``); None leaves it empty."""
    phi, wphi, th, wth, ln, v = (float(s) for s in state)
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    if command_stamp_ns is not None:
        msg.header.frame_id = 'none' if command_stamp_ns == NO_COMMAND \
            else str(command_stamp_ns)
    msg.name = list(STATE_JOINTS)
    msg.position = [phi, th, ln]
    msg.velocity = [wphi, wth, v]
    msg.effort = [0.0, float(requested_tension), float(applied_tension)]
    return msg


def _check_joint_state(msg: JointState, names: tuple, fields: tuple, what: str) -> None:
    if tuple(msg.name) != names:
        raise ConfigError(f'{what}: joint names {list(msg.name)!r}, expected {list(names)!r}')
    for field in fields:
        values = getattr(msg, field)
        if len(values) != len(names):
            raise ConfigError(f'{what}: {field} has {len(values)} values, expected '
                              f'{len(names)}')
        bad = [f'{n}={v!r}' for n, v in zip(names, values) if not math.isfinite(v)]
        if bad:
            raise ConfigError(f'{what}: non-finite {field}: {", ".join(bad)}')


def msg_to_state(msg: JointState) -> tuple[int, tuple, float]:
    """(stamp_ns, state in STATE_NAMES order, applied T [N]); ValueError if malformed."""
    _check_joint_state(msg, STATE_JOINTS, ('position', 'velocity', 'effort'), 'state')
    p, v = msg.position, msg.velocity
    state = (p[0], v[0], p[1], v[1], p[2], v[2])
    assert len(state) == len(STATE_NAMES)
    return stamp_to_ns(msg.header.stamp), tuple(float(s) for s in state), float(msg.effort[2])


def requested_tension(msg: JointState) -> float:
    """effort[1] of a ``tether/state_true`` message: T that entered the command path [N]."""
    _check_joint_state(msg, STATE_JOINTS, ('effort',), 'true state')
    return float(msg.effort[1])


def _kind(topic: str) -> str:
    """The kind a state of ``topic`` is sealed as: ``state`` or ``state_true``."""
    return topic.rstrip('/').rsplit('/', 1)[-1]


def seal_state(msg: JointState, token: str, topic: str) -> None:
    """Seal a state built by :func:`state_to_msg` for ``topic`` (``STATE_TOPIC``,
    ``STATE_TRUE_TOPIC``, relative or resolved) with the run's ``token``, in place: its
    ``header.frame_id`` becomes ``<frame_id>:<mac>`` (:func:`tether_rig.pairing.seal_state`)."""
    msg.header.frame_id = pairing.seal_state(
        token, _kind(topic), stamp_to_ns(msg.header.stamp),
        [*msg.position, *msg.velocity, *msg.effort], msg.header.frame_id)


def state_sealed(msg: JointState, token: str, topic: str) -> bool:
    """Whether a state received on ``topic`` carries the seal of the plant with ``token``."""
    return pairing.state_sealed(token, _kind(topic), msg.header.frame_id,
                                stamp_to_ns(msg.header.stamp),
                                [*msg.position, *msg.velocity, *msg.effort])


def state_cdr_fields(data: bytes) -> Optional[tuple[int, str, list[float]]]:
    """(stamp_ns, frame_id, position + velocity + effort) of a JointState's CDR bytes
    (little-endian, as rclpy writes them), read in place: several times cheaper than
    :func:`deserialize` (the recorder reads every state's seal). None if the bytes are not
    laid out so (big-endian, cut short, a frame_id that is not UTF-8)."""
    try:
        if data[:2] != b'\x00\x01':  # CDR little-endian
            return None
        sec, nanosec, size = struct.unpack_from('<iII', data, 4)
        frame_id = data[16:16 + size - 1].decode()
        at = 16 + size
        align = (lambda at, n: at + (-(at - 4) % n))  # offsets count from the CDR body
        at = align(at, 4)
        (names,) = struct.unpack_from('<I', data, at)
        at += 4
        for _ in range(names):
            at = align(at, 4)
            at += 4 + struct.unpack_from('<I', data, at)[0]
        values: list[float] = []
        for _ in range(3):  # position, velocity, effort
            at = align(at, 4)
            (n,) = struct.unpack_from('<I', data, at)
            at = align(at + 4, 8) if n else at + 4
            values += struct.unpack_from(f'<{n}d', data, at)
            at += 8 * n
    except (struct.error, UnicodeDecodeError):
        return None
    return sec * NS_PER_S + nanosec, frame_id, values


def fields_sealed(fields: tuple[int, str, list[float]], token: str, topic: str) -> bool:
    """:func:`state_sealed` of a state read by :func:`state_cdr_fields`."""
    stamp_ns, frame_id, values = fields
    return pairing.state_sealed(token, _kind(topic), frame_id, stamp_ns, values)


def command_stamp(msg: JointState) -> Optional[int]:
    """``header.frame_id`` of a realtime ``tether/state_true`` (its seal aside): the stamp
    [ns] of the command whose tension was requested over the step to this state,
    ``NO_COMMAND`` for ``none`` (the nominal or fail-safe tension), None when empty (not
    recorded: lockstep). ValueError if it is anything else."""
    text = pairing.state_body(msg.header.frame_id)
    if not text:
        return None
    if text == 'none':
        return NO_COMMAND
    if not (text.isascii() and text.isdigit()) or len(text) > 19:  # int64 nanoseconds
        raise ConfigError(f'true state: frame_id {text[:40]!r} is not a command stamp [ns]')
    return int(text)


def command_to_msg(tension: float, stamp_ns: int, seal: str = '') -> JointState:
    """A command; ``seal`` (:func:`tether_rig.pairing.seal`) goes in ``header.frame_id``."""
    if not math.isfinite(tension):
        raise ConfigError(f'refusing to build a command with non-finite tension {tension!r}')
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = seal
    msg.name = [COMMAND_JOINT]
    msg.effort = [float(tension)]
    return msg


def command_fields(msg: JointState) -> tuple[int, float, str]:
    """(stamp_ns, T [N], seal) of a command as sent, T possibly non-finite; ValueError if
    the message is not laid out as a command (names, one effort)."""
    if tuple(msg.name) != (COMMAND_JOINT,) or len(msg.effort) != 1:
        raise ConfigError(f'tension command: joint names {list(msg.name)!r} with '
                          f'{len(msg.effort)} effort value(s), expected [{COMMAND_JOINT!r}] '
                          'with 1')
    return stamp_to_ns(msg.header.stamp), float(msg.effort[0]), msg.header.frame_id


def msg_to_command(msg: JointState) -> tuple[int, float]:
    """(stamp_ns of the answered state, T [N]); ValueError if malformed."""
    _check_joint_state(msg, (COMMAND_JOINT,), ('effort',), 'tension command')
    return stamp_to_ns(msg.header.stamp), float(msg.effort[0])


def change_msg(text: str) -> String:
    """A record of ``tether/parameter_changes`` (:func:`tether_rig.changes.record`)."""
    return String(data=text)


def clock_msg(stamp_ns: int) -> Clock:
    return Clock(clock=ns_to_stamp(stamp_ns))


def diagnostics_msg(stamp_ns: int, name: str, level: str, message: str,
                    values: Mapping[str, object], token: str = '') -> DiagnosticArray:
    """One status; with the run's pairing ``token`` sealed in its ``hardware_id``
    (:func:`tether_rig.pairing.seal_status`), else ``hardware_id`` 'tether_hil'."""
    texts = {k: str(v) for k, v in values.items()}
    status = DiagnosticStatus(level=LEVELS[level], name=name, message=message,
                              hardware_id=pairing.seal_status(token, name, message, texts)
                              if token else 'tether_hil',
                              values=[KeyValue(key=k, value=v) for k, v in texts.items()])
    out = DiagnosticArray(status=[status])
    out.header.stamp = ns_to_stamp(stamp_ns)
    return out


def diagnostics_values(msg: DiagnosticArray) -> list[tuple[str, int, str, dict[str, str]]]:
    """[(name, level, message, {key: value})] of each status."""
    return [(s.name, int.from_bytes(s.level, 'little') if isinstance(s.level, bytes)
             else int(s.level), s.message, {kv.key: kv.value for kv in s.values})
            for s in msg.status]


def diagnostics_seals(msg: DiagnosticArray) -> list[str]:
    """The ``hardware_id`` of each status (the rig's nodes seal theirs in it)."""
    return [s.hardware_id for s in msg.status]


def markers_to_msg(shapes: Iterable[Shape], stamp_ns: int, frame_id: str) -> MarkerArray:
    """A MarkerArray of ``shapes`` (:class:`tether_rig.shapes.Shape`), each an ADD marker
    stamped ``stamp_ns`` in ``frame_id``: a SPHERE at its pose, an ARROW and a LINE_STRIP
    by their points (identity pose)."""
    stamp = ns_to_stamp(stamp_ns)
    out = MarkerArray()
    for shape in shapes:
        marker = Marker(ns=shape.ns, id=int(shape.id), type=getattr(Marker, shape.kind),
                        action=Marker.ADD)
        marker.header.stamp = stamp
        marker.header.frame_id = frame_id
        marker.pose.orientation.w = 1.0
        points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in shape.points]
        if shape.kind == 'SPHERE':
            marker.pose.position = points[0]
        else:
            marker.points = points
        marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in shape.scale)
        marker.color = ColorRGBA(**dict(zip('rgba', (float(v) for v in shape.color))))
        if shape.colors is not None:
            marker.colors = [ColorRGBA(**dict(zip('rgba', (float(v) for v in c))))
                             for c in shape.colors]
        out.markers.append(marker)
    return out


def msg_to_shapes(msg: MarkerArray) -> tuple[int, str, list[Shape]]:
    """(stamp_ns, frame_id, shapes) of a MarkerArray written by :func:`markers_to_msg`;
    ValueError if a marker is of another kind or action, or the markers disagree on the
    stamp or frame."""
    kinds = {getattr(Marker, kind): kind for kind in ('ARROW', 'SPHERE', 'LINE_STRIP')}
    headers = {(stamp_to_ns(m.header.stamp), m.header.frame_id) for m in msg.markers}
    if len(headers) != 1:
        raise ConfigError(f'markers: {len(headers)} different stamps or frames, expected 1')
    shapes = []
    for m in msg.markers:
        if m.type not in kinds or m.action != Marker.ADD:
            raise ConfigError(f'marker {m.ns}/{m.id}: type {m.type}, action {m.action}: not a '
                              'marker of the rig\'s view')
        p = m.pose.position
        points = [(p.x, p.y, p.z)] if kinds[m.type] == 'SPHERE' else \
            [(q.x, q.y, q.z) for q in m.points]
        colors = [(c.r, c.g, c.b, c.a) for c in m.colors] or None
        shapes.append(Shape(m.ns, m.id, kinds[m.type], points,
                            (m.scale.x, m.scale.y, m.scale.z),
                            (m.color.r, m.color.g, m.color.b, m.color.a), colors))
    stamp_ns, frame_id = headers.pop()
    return stamp_ns, frame_id, shapes


def view_signals_msg(values: Iterable[float], stamp_ns: int) -> JointState:
    """A ``tether/view_signals`` message: ``VIEW_SIGNALS`` in position, in that order."""
    position = [float(v) for v in values]
    if len(position) != len(VIEW_SIGNALS):
        raise ConfigError(f'view signals: {len(position)} values, expected '
                          f'{len(VIEW_SIGNALS)} ({", ".join(VIEW_SIGNALS)})')
    msg = JointState(name=list(VIEW_SIGNALS), position=position)
    msg.header.stamp = ns_to_stamp(stamp_ns)
    return msg


def msg_to_view_signals(msg: JointState) -> tuple[int, tuple[float, ...]]:
    """(stamp_ns, values in ``VIEW_SIGNALS`` order); ValueError if malformed."""
    _check_joint_state(msg, VIEW_SIGNALS, ('position',), 'view signals')
    return stamp_to_ns(msg.header.stamp), tuple(float(v) for v in msg.position)


def serialize(msg) -> bytes:
    """CDR bytes exactly as rclpy puts them on the wire."""
    return serialize_message(msg)


def deserialize(data: bytes, topic: str):
    return deserialize_message(data, message_type(topic))


def type_name(msg_type) -> str:
    """'pkg/msg/Name' of a generated message class."""
    module = msg_type.__module__.split('.')[0]
    return f'{module}/msg/{msg_type.__name__}'


def message_definition(msg_type) -> str:
    """ros2msg schema text with nested definitions, as rosbag2 writes it into MCAP.

    Each ``.msg`` file is read from ``share/<pkg>/msg`` of the prefix that holds the
    message package's Python code (``<prefix>/lib/pythonX.Y/site-packages/<pkg>``: the ROS
    wheels' venv, /opt/ros/<distro>, a colcon install), so the text describes the very
    classes that serialise the messages and no ``AMENT_PREFIX_PATH`` is needed (a colcon
    ``install/setup.bash`` sourced over the venv drops the venv from it). A package laid
    out otherwise is looked up in the ament index; found nowhere: RuntimeError naming it.
    """
    import importlib.util
    import os

    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    def share(pkg: str) -> Path:
        spec = importlib.util.find_spec(pkg)
        locations = list((spec.submodule_search_locations or []) if spec else [])
        for location in locations:
            parents = Path(location).resolve().parents
            if len(parents) > 3 and (parents[3] / 'share' / pkg / 'package.xml').is_file():
                return parents[3] / 'share' / pkg
        try:
            return Path(get_package_share_directory(pkg))
        except (PackageNotFoundError, OSError) as exc:  # OSError: AMENT_PREFIX_PATH unset
            raise RunError(
                f'no message definitions of {pkg}: no share/{pkg} beside its Python package '
                f'({", ".join(locations) or "not importable"}) nor in the ament index '
                f'(AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH", "")!r})') from exc

    def msg_file(full_name: str) -> str:
        pkg, _, name = full_name.split('/')
        return (share(pkg) / 'msg' / f'{name}.msg').read_text()

    root = type_name(msg_type)
    text = msg_file(root)
    seen: list[str] = []
    pending = _nested_types(text, root.split('/')[0])
    while pending:
        dep = pending.pop(0)
        if dep in seen:
            continue
        seen.append(dep)
        pending += _nested_types(msg_file(dep), dep.split('/')[0])
    parts = [text.rstrip('\n')]
    for dep in seen:
        pkg, _, name = dep.split('/')
        parts.append('=' * 80 + f'\nMSG: {pkg}/{name}\n' + msg_file(dep).rstrip('\n'))
    return '\n'.join(parts) + '\n'


_BUILTINS = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
             'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _nested_types(text: str, package: str) -> list[str]:
    """Complex field types of a .msg text, as 'pkg/msg/Name'."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line or '=' in line.split()[0]:
            continue
        words = line.split()
        if len(words) < 2 or '=' in words[1]:
            continue
        base = words[0].split('[')[0].split('<=')[0]
        if base in _BUILTINS:
            continue
        if '/' in base:
            pkg, name = base.split('/')[0], base.split('/')[-1]
        else:
            pkg, name = ('builtin_interfaces', base) if base in ('Time', 'Duration') \
                else (package, base)
        if f'{pkg}/msg/{name}' not in out:
            out.append(f'{pkg}/msg/{name}')
    return out


def rig_qos(publisher: bool = True, topic: str = ''):
    """QoS of ``tether/state``, ``tether/state_true``, ``tether/tension_command``,
    ``tether/parameter_changes`` and ``/clock`` (``topic``: the publisher's).

    Reliable, keep-last ``RIG_QOS_DEPTH``. The states and ``/clock``
    (:data:`VOLATILE_TOPICS`) are published volatile: a subscriber that joins late (``ros2
    topic echo --once``, a node with ``use_sim_time``) gets the present, not the history.
    None that counts misses the start: the plant holds its first state until its
    ``wait_for_subscribers`` match and each of its ``wait_for_nodes`` (the recorder, set by
    ``tether-hil run`` and the launch file) subscribes to both state topics. The command and
    ``tether/parameter_changes`` are transient-local, so a recorder whose subscription
    matched a moment late still receives the first (it asks for transient-local there). The
    nodes subscribe volatile, so a restarted controller answers only fresh states, and a
    lost or late state is re-sent by the lockstep plant rather than replayed from history.
    The deep history is what a reliable writer keeps for a reader that pauses (a chunk
    compressed, the law derived): with depth 10 a 30 ms pause of the recorder lost ~20
    states of a 700 steps/s run.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    durable = publisher and topic.lstrip('/') not in VOLATILE_TOPICS
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RIG_QOS_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                      else DurabilityPolicy.VOLATILE)


def view_qos(durable: bool = False):
    """QoS of the view node: reliable, keep-last ``VIEW_QOS_DEPTH``. Its publishers
    (``tether/markers``, ``tether/view_signals``) are volatile: the recorder records every
    view, a late viewer gets the next. Its subscriptions to the rig's topics
    (``durable``) ask for transient-local where the rig offers it (the command; the states
    and ``/clock`` are volatile, so a view node that starts after the loop shows the next
    state)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=VIEW_QOS_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                      else DurabilityPolicy.VOLATILE)
