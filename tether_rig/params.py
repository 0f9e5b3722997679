"""Parameters of the rig: every node's table, their coercion and the params-file reader.

Every parameter a node declares is listed once here as a :class:`ParamSpec`: the nodes
declare them from these tables with their descriptions, the offline tools read the same
ROS params files with :func:`read_params_file` and :func:`node_values`, and both coerce
with :func:`coerce`, so they see the same values and the same errors. The validating
dataclasses (``PlantConfig``, ``ControllerConfig``, ``RecorderConfig``) live with their
packages and build on these values.

Params-file layout (ROS 2 format): shared physics under ``/**``, node values under the node
name (``tether_plant``, ``tether_controller``, ``tether_recorder``).

The reader agrees with rcl's (``rcl_yaml_param_parser``, which reads ``--params-file`` for
the nodes), checked case by case against a real node in ``test/ros/test_params_agree.py``:

* it reads YAML events as rcl does: a section repeated (or in a second document) is merged,
  a later key winning per key; nested mappings under ``ros__parameters`` are parameter
  namespaces (``qos_overrides./clock.subscription.depth``); aliases are refused at the
  first one (so an alias bomb is never expanded), anchors alone are ignored;
* scalars are typed by rcl's rules (``get_value`` in ``parse.c``): quoted or ``!!str``:
  string; ``true``/``yes``/``on``... and ``false``/``no``/``off``...: bool; what C's
  ``strtol(s, 0)`` reads whole without overflow: int (``0x10`` is 16, ``010`` is 8); what
  ``strtod`` reads whole without overflow or underflow, and ``.inf``/``.nan``: float;
  anything else a string (``6_678_137.0``, ``1e400``, a 401-digit integer, ``null``);
* section names as rcl and the Python client library match them: ``/**`` and ``/*`` for
  every node, ``tether_plant``, ``/tether_plant`` and ``/**/tether_plant`` for one node;
* ``use_sim_time``, ``start_type_description_service`` and ``qos_overrides.*`` (the client
  library's own parameters) are accepted and type-checked as the nodes do, and ignored for
  physics.

Beyond rcl (which has no such limits): a file larger than ``MAX_FILE_BYTES`` or nested
deeper than ``MAX_DEPTH`` is refused with the reason, and an unknown section is refused as
a likely typo.

Unset: a value ``null`` (or ``~``: what ``ros2 param dump`` writes for a declared but unset
parameter, and what rcl hands the node as the string ``'null'``), an empty list (rcl's
NOT_SET) and a NOT_SET value set at run time all mean "not given": the parameter's
default, None for an optional parameter.
"""
from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional, Sequence

import yaml

from tether_rig.errors import QUOTE_LIMIT, ConfigError, quote
from tether_rig.names import (CONTROLLER_NODE, MODES, NODE_NAMES, PLANT_NODE, RECORDER_NODE,
                              ROS_PARAMETERS, SHARED_SECTION, STATE_NAMES, VIEW_NODE)

MAX_FILE_BYTES = 1 << 20  # 1 MiB; the shipped files are ~2 kB
MAX_DEPTH = 16  # nested mappings and lists; qos_overrides, the deepest real use, needs 6
UNSET_WORDS = frozenset({'null', 'Null', 'NULL', '~'})

# The defaults of the controller's optional parameters (used when they are unset).
DEFAULT_POLES = (-1.0, -1.5, -2.0, -2.5)  # closed-loop in-plane poles [Omega]
DEFAULT_DECAY_PER_ORBIT = 40.0  # slope of 1/A^2 [rad^-2 per orbit]
# Rupp's (a, b): A^- poles -1.11 +- 1.47j, -0.89 +- 1.36j [Omega] at 300 km / 20 km outward
# (inward -0.94 +- 1.52j, -1.06 +- 1.30j), damping ratio >= 0.55; near the best slowest pole
# of a grid over a in [3.5, 12], b in [1, 8]. (4, 3) is Hurwitz too, with a pair at 0.31
# damping; a <= 3 (the radial gravity-gradient stiffness 3 Omega^2) is not, or barely.
DEFAULT_RUPP = (6.0, 4.0)
DEFAULT_SCHEDULE_FRACTION = 0.8  # of the band each side of the nominal tension
DEFAULT_N_BAR_MAX = 1.0e8  # [s^2/rad]: knee at ~0.5 deg in the default case
# law pump (tether_controller/law/pump.py): pump_gain [-], pump_phase delta [rad],
# pump_on_amplitude and pump_off_amplitude [rad] and the settling poles, chosen with the
# pumping poles of config/pump.yaml by a seeded search on the default and inward cases
# against issue 14's bounds (README, law pump)
DEFAULT_PUMP = (2.91, math.radians(196.0) - 2.0 * math.pi, math.radians(1.05), math.radians(0.86))
DEFAULT_SETTLE_POLES = (-3.61, -3.22, -2.81, -2.15)  # [Omega]
DEFAULT_PUMP_POLES = (-2.09, -0.96, -0.91, -0.77)  # law pump's A^- poles while pumping [Omega]


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: name, kind (float, int, str, bool, float_array, str_array),
    default (None: optional, unset), help."""

    name: str
    kind: str
    default: Any
    description: str


# Shared by every node (the ``/**`` section): physics, actuator limits and the rig's clock.
SHARED_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('orbit_radius', 'float', 6_678_137.0,
              'r0 [m]: radius of the main satellite\'s circular orbit'),
    ParamSpec('gravitational_parameter', 'float', 3.986004418e14,
              'mu [m^3/s^2]: gravitational parameter of the central body'),
    ParamSpec('subsatellite_mass', 'float', 500.0, 'm [kg]: subsatellite mass'),
    ParamSpec('nominal_length', 'float', 20_000.0, 'l* [m]: station-keeping tether length'),
    ParamSpec('equilibrium', 'str', 'outward',
              'outward (x0, theta = 0, subsatellite above) or inward (x~0, theta = pi)'),
    ParamSpec('tension_min', 'float', 5.0, 'smallest tether tension magnitude -T [N], >= 0'),
    ParamSpec('tension_max', 'float', 100.0, 'largest tether tension magnitude -T [N]'),
    ParamSpec('control_period', 'float', 5.0,
              'simulation time between commands [s] (and between states, unless plant_rate is '
              'set); T is held over it'),
    ParamSpec('mode', 'str', 'lockstep',
              'lockstep (the plant waits for each command, the controller answers each '
              'state) or realtime (wall clock x time_scale; the controller on its own timer '
              'at control_period)'),
    ParamSpec('time_scale', 'float', 1.0,
              'realtime mode: simulated seconds per wall-clock second'),
    ParamSpec('pairing_token', 'str', '',
              'key of the seal on each tension command (tether_rig.pairing): the plant '
              'obeys only the controller sealing with the same token; tether-hil run draws '
              'a random one per run'),
)

# Fault injection (tether_sim.faults); the defaults inject nothing.
_CHANNELS = ' (order ' + ', '.join(STATE_NAMES) + '; rad, rad/s, rad, rad/s, m, m/s)'
FAULT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('sensor_bias', 'float_array', [0.0] * 6,
              'added to the true state in the published tether/state' + _CHANNELS),
    ParamSpec('sensor_noise_std', 'float_array', [0.0] * 6,
              'standard deviation of white Gaussian noise on the published state, >= 0'
              + _CHANNELS),
    ParamSpec('sensor_quantum', 'float_array', [0.0] * 6,
              'quantisation step of the published state, >= 0, 0: none' + _CHANNELS),
    ParamSpec('fault_seed', 'int', 0,
              'seed of the sensor noise and command drops (runs with one seed are identical)'),
    ParamSpec('command_delay_periods', 'int', 0,
              'a command takes effect this many control periods late; the last delivered '
              'one (first: the nominal tension) is held meanwhile'),
    ParamSpec('command_drop_probability', 'float', 0.0,
              'chance in [0, 1) that a period\'s command is lost (the last one is held)'),
    ParamSpec('actuator_time_constant', 'float', 0.0,
              'tau [s] of a first-order tension actuator lag, sampled at the control period; '
              '0: none'),
    ParamSpec('actuator_rate_limit', 'float', 0.0,
              'largest change of the applied tension [N/s]; 0: unlimited'),
    ParamSpec('scheduled_faults', 'str_array', None,
              'list of "controller_silent t1 t2" (commands ignored, fail-safe nominal '
              'tension) and "tension_stuck T t1 t2" (T [N] applied, negative pulls), '
              'active for simulation time t1 <= t < t2 [s]'),
)
PLANT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('initial_offset', 'float_array', [0.0] * 6,
              'added to the equilibrium state, order ' + ', '.join(STATE_NAMES)
              + ' [rad, rad/s, rad, rad/s, m, m/s]'),
    ParamSpec('command_timeout', 'float', 30.0,
              'realtime mode: a command older than this (simulation time) [s] triggers the '
              'fail-safe nominal tension'),
    ParamSpec('plant_rate', 'float', 0.0,
              'realtime mode: physics steps per simulated second [Hz], each integrating '
              '1/plant_rate with the latest command held and publishing the state; at least '
              '1/control_period; 0: one step per control_period (lockstep: must be 0)'),
    ParamSpec('realtime_priority', 'int', 50,
              'realtime mode: SCHED_FIFO priority (1..99) of the plant\'s loop thread (its '
              'executor thread one lower), with its memory locked (mlockall), when the system '
              'grants it (what was is logged and reported on /diagnostics; refused, the plant '
              'runs with normal scheduling); 0: normal scheduling'),
    ParamSpec('stop_after_steps', 'int', 0,
              'stop (exit 0) after this many plant steps (control periods, or physics steps '
              'at plant_rate); 0 runs until shut down'),
    ParamSpec('wait_for_subscribers', 'int', 1,
              'hold the first state until this many subscribers match tether/state '
              '(controller, recorder), so no node misses the start'),
    ParamSpec('lockstep_timeout', 'float', 10.0,
              'lockstep mode: once commands have come, a state unanswered for this long '
              '[s of wall time] is stepped under the fail-safe nominal tension, so a dead '
              'controller cannot hang the rig; 0 waits forever'),
) + FAULT_PARAMS

CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('law', 'str', 'centre_manifold',
              'centre_manifold (Ji & Gao), linear (the linear part alone, u~ = 0), rupp '
              '(length/length-rate baseline), scheduled (n_bar scheduled on the amplitude) or '
              'pump (the tether reeled at twice the libration frequency, phase-locked to phi)'),
    ParamSpec('k1', 'float', None, 'K1 [1/s^2] of eq. (7), on theta~; unset: use poles'),
    ParamSpec('k2', 'float', None, 'K2 [1/s] of eq. (7), on omega_theta'),
    ParamSpec('k3', 'float', None, 'K3 [1/s^2] of eq. (7), on l~ = l - l*'),
    ParamSpec('k4', 'float', None, 'K4 [1/s] of eq. (7), on v'),
    ParamSpec('closed_loop_poles', 'float_array', None,
              'four negative real poles of A^- [Omega], instead of k1..k4; default '
              + ', '.join(f'{p:g}' for p in DEFAULT_POLES) + ' when neither is set (law '
              'pump, its poles while pumping: ' + ', '.join(f'{p:g}' for p in DEFAULT_PUMP_POLES)
              + ')'),
    ParamSpec('m_bar', 'float', 0.0,
              'free manifold parameter eta_1^11 of eq. (24) [s/rad]: theta~ per phi omega_phi'),
    ParamSpec('n_bar', 'float', None,
              'free manifold parameter eta_1^02 of eq. (24) [s^2/rad]: theta~ per omega_phi^2; '
              'sets lambda; instead of decay_per_orbit'),
    ParamSpec('p_bar', 'float', 0.0,
              'free manifold parameter eta_3^02 of eq. (24) [m s^2/rad^2]: l~ per '
              'omega_phi^2'),
    ParamSpec('decay_per_orbit', 'float', None,
              'target slope of 1/A^2 [rad^-2 per orbit], solved for n_bar; default '
              f'{DEFAULT_DECAY_PER_ORBIT:g} when n_bar is not set'),
    ParamSpec('rupp_a', 'float', None,
              'law rupp: a of T = -m (u + Omega^2 (a l~ + b v / Omega)) [-]; default '
              f'{DEFAULT_RUPP[0]:g}'),
    ParamSpec('rupp_b', 'float', None, f'law rupp: b of the same law [-]; default '
              f'{DEFAULT_RUPP[1]:g}'),
    ParamSpec('schedule_fraction', 'float', None,
              'law scheduled: share of the band between the nominal tension and each limit '
              'that the quadratic tension swing on the centre manifold, m max|u~ - K eta|, '
              'may use, in (0, 1]; default '
              f'{DEFAULT_SCHEDULE_FRACTION:g}'),
    ParamSpec('n_bar_max', 'float', None,
              'law scheduled: largest |n_bar| [s^2/rad], reached at small amplitude; default '
              f'{DEFAULT_N_BAR_MAX:g}'),
    ParamSpec('pump_gain', 'float', None,
              'law pump: amplitude of the tension wave at twice the libration frequency, in '
              'nominal tensions (F = pump_gain m u), > 0; a few saturate it (bang-bang); '
              f'default {DEFAULT_PUMP[0]:g}'),
    ParamSpec('pump_phase', 'float', None,
              'law pump: delta [rad], phase of the tension wave behind cos 2s (psi = l phi = '
              f'A cos s), in [-pi, pi]; default {DEFAULT_PUMP[1]:.6g}'),
    ParamSpec('pump_on_amplitude', 'float', None,
              'law pump: A_on [rad], amplitude above which the pumping is full; default '
              f'{DEFAULT_PUMP[2]:.6g} ({math.degrees(DEFAULT_PUMP[2]):g} deg)'),
    ParamSpec('pump_off_amplitude', 'float', None,
              'law pump: A_off [rad], amplitude below which it stops (the linear law with '
              f'pump_settle_poles), 0 < A_off < A_on; default {DEFAULT_PUMP[3]:.6g} '
              f'({math.degrees(DEFAULT_PUMP[3]):g} deg)'),
    ParamSpec('pump_settle_poles', 'float_array', None,
              'law pump: four negative real poles of A^- [Omega] of the settling gains, used '
              'as the pumping fades; default '
              + ', '.join(f'{p:g}' for p in DEFAULT_SETTLE_POLES)),
)

RECORDER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('bag_path', 'str', '',
              'directory of the bag to write (required); it must not exist or be empty '
              'unless overwrite is true'),
    ParamSpec('overwrite', 'bool', False,
              'replace an existing bag at bag_path (only a directory holding a bag\'s files)'),
)

VIEW_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('view_rate', 'float', 10.0,
              'tether/markers and tether/view_signals per second of wall time [Hz], in '
              '(0, 100]: the latest true state, never every step'),
    ParamSpec('trail_points', 'int', 200,
              'subsatellite positions in the fading trail, in [0, 100000] (0: none)'),
    ParamSpec('show_axes', 'bool', True,
              'draw the local vertical, along-track and orbit-normal axes'),
    ParamSpec('foxglove_port', 'int', 0,
              'port of a Foxglove WebSocket server streaming the view and the rig\'s '
              'topics, in [0, 65535]; 0: no server'),
    ParamSpec('foxglove_host', 'str', '127.0.0.1',
              'address the Foxglove server listens on (default: this machine only)'),
)

# The rig's clock: every node must see the same values (check_shared_clock).
CLOCK_PARAMS = ('mode', 'time_scale')
# What each node declares, shared section first.
NODE_SPECS: dict[str, tuple[ParamSpec, ...]] = {
    PLANT_NODE: SHARED_PARAMS + PLANT_PARAMS,
    CONTROLLER_NODE: SHARED_PARAMS + CONTROLLER_PARAMS,
    RECORDER_NODE: SHARED_PARAMS + RECORDER_PARAMS,
    VIEW_NODE: SHARED_PARAMS + VIEW_PARAMS,
}

# The ROS client library's own parameters, which every node has: accepted, type-checked,
# no physics.
CLIENT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('use_sim_time', 'bool', False, 'client library: clock from /clock'),
    ParamSpec('start_type_description_service', 'bool', True,
              'client library: serve type descriptions'),
)
QOS_OVERRIDES_PREFIX = 'qos_overrides.'  # QoS overrides, read by the client library


def is_client_parameter(name: str) -> bool:
    """A parameter that the client library itself declares or reads (not the rig's)."""
    return name.startswith(QOS_OVERRIDES_PREFIX) or name in {s.name for s in CLIENT_PARAMS}


# --- values: coercion shared by nodes and the file reader -----------------------------------

def is_unset(value: Any) -> bool:
    """None (NOT_SET) or a null word: the parameter is not given (see the module doc)."""
    return value is None or (isinstance(value, str) and value in UNSET_WORDS)


def coerce(spec: ParamSpec, value: Any) -> Any:
    """Check a raw value against its spec; integers are accepted where floats are meant.

    An unset value (:func:`is_unset`) gives the spec's default. Raises ConfigError.
    """
    if is_unset(value):
        return list(spec.default) if isinstance(spec.default, list) else spec.default

    def number(v: Any, what: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f'{what} = {quote(v)}: must be a number')
        try:
            return float(v)
        except OverflowError:  # an int beyond float range: rcl makes it a string anyway
            raise ConfigError(f'{what} = {quote(v)}: must be a number within float range '
                              '(|x| < 1.8e308)') from None

    if spec.kind == 'float':
        return number(value, spec.name)
    if spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be an integer')
        return value
    if spec.kind == 'str':
        if not isinstance(value, str):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be a string')
        return value
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be true or false')
        return value
    if spec.kind == 'float_array':
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be a list of numbers')
        return [number(v, f'{spec.name}[{i}]') for i, v in enumerate(value)]
    if spec.kind == 'str_array':
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) \
                or not all(isinstance(v, str) for v in value):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be a list of strings')
        return list(value)
    raise AssertionError(f'unknown parameter kind {spec.kind!r}')


def resolve(specs: Sequence[ParamSpec], given: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Defaults overridden by ``given``; any name in ``given`` not in ``specs`` is an error.

    A default of None means "not set" (an optional alternative, such as n_bar).
    """
    known = {s.name: s for s in specs}
    unknown = sorted(str(name) for name in set(given) - set(known))
    if unknown:
        names = ', '.join(n if len(n) <= QUOTE_LIMIT else quote(n) for n in unknown)
        raise ConfigError(f'{where}: unknown parameter(s) {names}; '
                          f'known: {", ".join(sorted(known))}')
    return {name: coerce(s, given[name]) if name in given else coerce(s, None)
            for name, s in known.items()}


def recorded_values(recorded: Mapping[str, Any], specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Resolve a node's full parameter set as fetched from it or recorded in a bag.

    The ROS client library adds its own parameters (use_sim_time, ...), which are dropped;
    None (NOT_SET) stands for an optional parameter left unset.
    """
    names = {s.name for s in specs}
    return resolve(specs, {k: v for k, v in recorded.items() if k in names},
                   'recorded parameters')


# --- the params-file reader (rcl's rules, see the module docstring) -------------------------

_TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
_FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
_SPECIAL_FLOATS = {f'{sign}.{word}': float(f'{sign or "+"}{word}')
                   for sign in ('', '+', '-') for word in ('inf', 'Inf', 'INF')}
_SPECIAL_FLOATS.update({f'.{word}': math.nan for word in ('nan', 'NaN', 'NAN')})
_WS = '[ \t\n\v\f\r]*'  # C's isspace, which strtol and strtod skip first
_STRTOL = re.compile(_WS + r'([-+]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_STRTOD = re.compile(_WS + r'[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?'
                     r'|0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][-+]?[0-9]+)?'
                     r'|inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)', re.IGNORECASE)
_INT64 = 1 << 63
_STR_TAG = 'tag:yaml.org,2002:str'


def _c_int(text: str) -> Optional[int]:
    """``strtol(text, &end, 0)`` read whole without ERANGE, else None."""
    match = _STRTOL.fullmatch(text)
    if match is None:
        return None
    sign, digits = match.groups()
    base = 16 if digits[:2] in ('0x', '0X') else 8 if digits[:1] == '0' else 10
    value = int(digits, base) * (-1 if sign == '-' else 1)
    return value if -_INT64 <= value < _INT64 else None


def _c_float(text: str) -> Optional[float]:
    """``strtod(text, &end)`` read whole without ERANGE (overflow, underflow), else None."""
    if text in _SPECIAL_FLOATS:
        return _SPECIAL_FLOATS[text]
    if _STRTOD.fullmatch(text) is None:
        return None
    body = text.lstrip(' \t\n\v\f\r').lower()
    if body.lstrip('+-').startswith(('inf', 'nan')):
        return float(body.split('(')[0])
    hexadecimal = 'x' in body
    try:
        value = float.fromhex(body) if hexadecimal else float(body)
    except OverflowError:  # float.fromhex: too large
        return None
    if math.isinf(value):
        return None  # overflow: ERANGE
    mantissa = body.split('p' if hexadecimal else 'e')[0].lstrip('+-').removeprefix('0x')
    if abs(value) < sys.float_info.min and re.search('[1-9a-f]', mantissa):
        return None  # underflow (to zero or a subnormal): glibc sets ERANGE
    return value


def scalar_value(text: str, quoted: bool) -> Any:
    """A scalar typed as rcl's ``get_value``: bool, int, float or string."""
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    as_int = _c_int(text)
    if as_int is not None:
        return as_int
    as_float = _c_float(text)
    return text if as_float is None else as_float


def _bounded_text(p: Path) -> str:
    """The file's text, refused beyond ``MAX_FILE_BYTES`` (never read past the bound)."""
    try:
        with open(p, 'rb') as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ConfigError(f'params file {str(p)!r}: cannot read it ({err.strerror})') from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f'params file {str(p)!r}: larger than {MAX_FILE_BYTES} bytes, the '
                          'bound the tools read (a params file is a few kB)')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ConfigError(f'params file {str(p)!r}: not UTF-8 text (byte {err.start})') from None


def _events(p: Path, text: str, bounds_only: bool = False) -> Iterator[yaml.Event]:
    """YAML events with clear one-line errors; the depth bound is checked as they come.

    ``bounds_only``: only the depth bound refuses; the events end quietly at an alias or a
    syntax error (for a caller that leaves those to rcl).
    """
    depth = 0
    try:
        for event in yaml.parse(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    raise ConfigError(
                        f'params file {str(p)!r}: nested deeper than {MAX_DEPTH} levels at line '
                        f'{event.start_mark.line + 1} (a params file needs at most 6; the bound '
                        'keeps a parser bomb out)')
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(event, yaml.AliasEvent):
                if bounds_only:
                    return
                raise ConfigError(f'params file {str(p)!r}: alias *{event.anchor} at line '
                                  f'{event.start_mark.line + 1}: aliases and merge keys are not '
                                  'supported (rcl refuses them)')
            yield event
    except yaml.YAMLError as err:  # one line: where and what, as the YAML parser says
        if bounds_only:
            return
        mark = getattr(err, 'problem_mark', None)
        where = '' if mark is None else f' at line {mark.line + 1}, column {mark.column + 1}'
        what = getattr(err, 'problem', None) or str(err).replace('\n', ' ')
        raise ConfigError(f'params file {str(p)!r}: YAML syntax error{where}: {what}') from None


def _section_name(p: Path, name: str) -> str:
    """``/**`` for a wildcard section, else the node it names (``/tether_plant`` too)."""
    if name in ('/**', '/*'):
        return SHARED_SECTION
    node = name.removeprefix('/').removeprefix('**/')
    if node not in NODE_NAMES:
        raise ConfigError(f'params file {str(p)!r}: unknown section {quote(name)}; expected '
                          f'{", ".join((SHARED_SECTION,) + NODE_NAMES)}')
    return node


def _parse(p: Path, events: Iterator[yaml.Event]) -> dict[str, dict[str, Any]]:
    """rcl's walk over the events: node keys, then ``ros__parameters``, then values.

    Section names are checked once the whole file has parsed, so a file that rcl refuses
    is refused for rcl's reason.
    """
    raw: dict[str, dict[str, Any]] = {}

    def fail(event: yaml.Event, what: str) -> ConfigError:
        return ConfigError(f'params file {str(p)!r}: {what} at line {event.start_mark.line + 1}')

    def value(event: yaml.Event, where: str) -> Any:
        if isinstance(event, yaml.ScalarEvent):
            quoted = event.style in ("'", '"')
            if not event.value and not quoted:
                raise fail(event, 'no value')
            return scalar_value(event.value, quoted or event.tag == _STR_TAG)
        if not isinstance(event, yaml.SequenceStartEvent):
            raise fail(event, 'expected a value or a list')
        items = []
        for item in events:
            if isinstance(item, yaml.SequenceEndEvent):
                break
            if not isinstance(item, yaml.ScalarEvent):
                raise fail(item, 'a list of parameters holds only numbers, strings or bools')
            items.append(value(item, where))
        kinds = {type(v).__name__ for v in items}
        if len(kinds) > 1:  # rcl: "Sequence should be of same type"
            raise fail(event, f'{where} = {quote(items)} mixes {" and ".join(sorted(kinds))}; ROS '
                       'needs one type per list (write 0.0, not 0, in a list of floats)')
        return items or None  # [] is NOT_SET in rcl

    def parameters(params: dict[str, Any], section: str, prefix: str) -> None:
        for key in events:
            if isinstance(key, yaml.MappingEndEvent):
                return
            if not isinstance(key, yaml.ScalarEvent) or not key.value:
                raise fail(key, 'a parameter name must be a non-empty scalar')
            name = prefix + key.value
            head = next(events)
            if isinstance(head, yaml.MappingStartEvent):
                parameters(params, section, name + '.')
            else:
                params[name] = value(head, f'{section}.{name}')  # a repeated key: the later wins

    def nodes(names: tuple[str, ...]) -> None:
        for key in events:
            if isinstance(key, yaml.MappingEndEvent):
                return
            if not isinstance(key, yaml.ScalarEvent) or not key.value:
                raise fail(key, 'a node name must be a non-empty scalar (rcl: "Sequences '
                           'cannot be key")')
            head = next(events)
            if key.value.startswith(ROS_PARAMETERS):
                if not names:
                    raise fail(key, f'{ROS_PARAMETERS} needs a node name above it')
                if not isinstance(head, yaml.MappingStartEvent):
                    raise fail(head, f'{ROS_PARAMETERS} must be a mapping of parameter names '
                               'to values')
                section = '/'.join(names)
                parameters(raw.setdefault(section, {}), section, '')
            elif isinstance(head, yaml.MappingStartEvent):
                nodes(names + (key.value,))
            else:
                raise fail(head, f'cannot have a value before {ROS_PARAMETERS}')

    for event in events:
        if isinstance(event, yaml.MappingStartEvent):
            nodes(())
        elif isinstance(event, (yaml.SequenceStartEvent, yaml.ScalarEvent)):
            raise fail(event, 'expected a mapping of node sections')
    sections: dict[str, dict[str, Any]] = {}
    for name, params in raw.items():
        sections.setdefault(_section_name(p, name), {}).update(params)
    return sections


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse a ROS 2 params file into ``{section: {name: value}}`` as rcl does.

    Sections are ``/**`` and node names; values as rcl types them (see the module
    docstring). Raises ConfigError with one line naming the file, the place and the rule,
    also when the nodes would disagree on the rig's clock (:func:`check_shared_clock`).
    """
    p = Path(path)
    sections = _parse(p, _events(p, _bounded_text(p)))
    check_shared_clock(sections, f'params file {str(p)!r}')
    return sections


def check_shared_clock(sections: Mapping[str, Mapping[str, Any]], where: str) -> None:
    """ConfigError if the nodes the file configures (has a section for) would see different
    values of a ``CLOCK_PARAMS`` parameter: one set in a node's section only, say ``mode:
    realtime`` under ``tether_plant`` with a ``tether_controller`` section too, leaves the
    controller answering each state as in lockstep. (A file for one node, as ``ros2 param
    dump`` writes, has nothing to disagree with.)"""
    shared = sections.get(SHARED_SECTION, {})
    nodes = [node for node in NODE_SPECS if node in sections]
    for name in CLOCK_PARAMS:
        spec = next(s for s in SHARED_PARAMS if s.name == name)
        seen = {node: sections[node].get(name, shared.get(name, spec.default)) for node in nodes}
        if not all(_valid_clock(spec, value) for value in seen.values()):
            continue  # a bad value: its own error (naming the parameter and rule) comes later
        own = [node for node in nodes if name in sections[node]]
        differ = [(a, b) for a in own for b in nodes if seen[a] != seen[b]]
        if differ:
            a, b = differ[0]
            raise ConfigError(
                f'{where}: {name} is {quote(seen[a])} for {a} but {quote(seen[b])} for {b}: '
                f'{name} is the rig\'s clock and every node must share it; set it under '
                f'{SHARED_SECTION}, not in a node\'s section')


def _valid_clock(spec: ParamSpec, value: Any) -> bool:
    try:
        value = coerce(spec, value)
    except ConfigError:
        return False
    return value in MODES if spec.name == 'mode' else math.isfinite(value) and value > 0


def check_params_file(path: str | Path) -> None:
    """ConfigError if the file breaks a bound of :func:`read_params_file` that rcl does not
    have (size, nesting depth) or splits the rig's clock (:func:`check_shared_clock`): the
    nodes call it before rcl reads the file, so that they refuse what the tools refuse.
    Everything else is left to rcl."""
    p = Path(path)
    if p.is_dir() or not os.access(p, os.R_OK):
        return  # rcl says why it cannot read it
    text = _bounded_text(p)
    for _ in _events(p, text, bounds_only=True):
        pass
    try:
        sections = _parse(p, _events(p, text))
    except ConfigError:
        return  # rcl says why (or reads it as it does)
    check_shared_clock(sections, f'params file {str(p)!r}')


def params_file_arguments(args: Sequence[str]) -> list[str]:
    """The ``--params-file FILE`` paths of a command line (after ``--ros-args``)."""
    return [args[i + 1] for i in range(len(args) - 1) if args[i] == '--params-file']


def node_values(sections: Mapping[str, Mapping[str, Any]], node: str,
                specs: Optional[Sequence[ParamSpec]] = None) -> dict[str, Any]:
    """What ``node`` sees: ``/**`` merged with its own section, resolved against ``specs``
    (default: the node's table). The client library's own are checked, then dropped."""
    given = {**sections.get(SHARED_SECTION, {}), **sections.get(node, {})}
    client = {s.name: s for s in CLIENT_PARAMS}
    for name in [n for n in given if is_client_parameter(n)]:
        if name in client:
            coerce(client[name], given[name])
        del given[name]
    return resolve(NODE_SPECS[node] if specs is None else specs, given, f'node {node}')


__all__ = ['ParamSpec', 'SHARED_PARAMS', 'FAULT_PARAMS', 'PLANT_PARAMS', 'CONTROLLER_PARAMS',
           'RECORDER_PARAMS', 'VIEW_PARAMS', 'NODE_SPECS', 'CLIENT_PARAMS', 'MAX_FILE_BYTES',
           'MAX_DEPTH',
           'coerce', 'resolve', 'recorded_values', 'read_params_file', 'node_values',
           'check_params_file', 'check_shared_clock', 'CLOCK_PARAMS', 'params_file_arguments',
           'is_unset', 'is_client_parameter', 'scalar_value']
