"""Parameters: one declarative table, self-validating frozen dataclasses, params files.

Every parameter a node declares is listed once here (or in
``tether_controller.params``) as a :class:`ParamSpec`. The nodes declare them from
the table with its descriptions; the offline tools read the same ROS params files
with :func:`load_params_file`, so both see the same values and the same errors.

Params-file layout (ROS 2 format): shared physics under ``/**``, node values under
the node name (``tether_plant``, ``tether_controller``, ``tether_recorder``).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from tether_sim.model import EQUILIBRIA, STATE_NAMES, TetherSystem

from tether_rig.names import (CONTROLLER_NODE, NODE_NAMES, PLANT_NODE,  # noqa: F401
                              RECORDER_NODE, ROS_PARAMETERS, SHARED_SECTION)

MODES = ('lockstep', 'realtime')


class _RosYamlLoader(yaml.SafeLoader):
    """SafeLoader that reads floats as rcl's params parser does (``3.986e14`` is a float).

    PyYAML follows YAML 1.1, where an exponent needs a dot and a sign; rcl converts any
    plain scalar that parses as a number.
    """


_RosYamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)?(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)$'
               r'|^[-+]?[0-9][0-9_]*\.[0-9_]*$|^[-+]?\.[0-9]+$'
               r'|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$'),
    list('-+0123456789.'))


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: name, kind (float, int, str, bool, float_array, str_array),
    default, help."""

    name: str
    kind: str
    default: Any
    description: str


# Shared by every node (the ``/**`` section): physics and actuator limits.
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
              'simulation time between states / commands [s]; T is held over it'),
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
    ParamSpec('mode', 'str', 'lockstep',
              'lockstep (wait for each command) or realtime (wall clock x time_scale)'),
    ParamSpec('time_scale', 'float', 1.0,
              'realtime mode: simulated seconds per wall-clock second'),
    ParamSpec('command_timeout', 'float', 30.0,
              'realtime mode: a command older than this (simulation time) [s] triggers the '
              'fail-safe nominal tension'),
    ParamSpec('stop_after_steps', 'int', 0,
              'stop (exit 0) after this many control periods; 0 runs until shut down'),
    ParamSpec('wait_for_subscribers', 'int', 1,
              'hold the first state until this many subscribers match tether/state '
              '(controller, recorder), so no node misses the start'),
    ParamSpec('lockstep_timeout', 'float', 10.0,
              'lockstep mode: once commands have come, a state unanswered for this long '
              '[s of wall time] is stepped under the fail-safe nominal tension, so a dead '
              'controller cannot hang the rig; 0 waits forever'),
) + FAULT_PARAMS


@dataclass(frozen=True)
class TensionLimits:
    """Physical tension magnitude bounds; the tether can only pull (T <= 0)."""

    tension_min: float  # min of -T [N]
    tension_max: float  # max of -T [N]

    def __post_init__(self) -> None:
        require_finite('tension_min', self.tension_min)
        require_finite('tension_max', self.tension_max)
        if self.tension_min < 0.0:
            raise ValueError(f'tension_min = {self.tension_min!r}: must be >= 0 '
                             '(a tether cannot push)')
        if self.tension_max <= self.tension_min:
            raise ValueError(f'tension_max = {self.tension_max!r}: must be > tension_min '
                             f'= {self.tension_min!r}')

    def clamp(self, tension: float) -> tuple[float, bool]:
        """Clamp a command T [N] (negative = pulling) to the band; return (T, clamped)."""
        if not math.isfinite(tension):
            raise ValueError(f'tension command {tension!r} is not finite')
        lo, hi = -self.tension_max, -self.tension_min
        if tension < lo:
            return lo, True
        if tension > hi:
            return hi, True
        return tension, False


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant node needs, validated as a whole."""

    system: TetherSystem
    limits: TensionLimits
    control_period: float  # [s]
    initial_offset: tuple[float, ...] = field(default=(0.0,) * 6)  # SI, STATE_NAMES order
    mode: str = 'lockstep'
    time_scale: float = 1.0  # simulated s per wall-clock s
    command_timeout: float = 30.0  # [s] of simulation time
    stop_after_steps: int = 0  # 0: run until shut down
    wait_for_subscribers: int = 1
    lockstep_timeout: float = 10.0  # [s] of wall time; 0: wait forever
    faults: Any = None  # a tether_sim.faults.FaultConfig; None: no fault

    def __post_init__(self) -> None:
        from tether_sim.faults import FaultConfig  # (faults imports this module)

        if self.faults is None:
            object.__setattr__(self, 'faults', FaultConfig())
        elif not isinstance(self.faults, FaultConfig):
            raise ValueError(f'faults = {self.faults!r}: must be a FaultConfig')
        require_positive('control_period', self.control_period)
        if len(self.initial_offset) != len(STATE_NAMES):
            raise ValueError(f'initial_offset = {list(self.initial_offset)!r}: needs '
                             f'{len(STATE_NAMES)} numbers ({", ".join(STATE_NAMES)})')
        for name, value in zip(STATE_NAMES, self.initial_offset):
            require_finite(f'initial_offset[{name}]', value)
        if self.mode not in MODES:
            raise ValueError(f'mode = {self.mode!r}: must be one of {", ".join(MODES)}')
        require_positive('time_scale', self.time_scale)
        require_positive('command_timeout', self.command_timeout)
        for name in ('stop_after_steps', 'wait_for_subscribers'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f'{name} = {value!r}: must be an integer >= 0')
        require_finite('lockstep_timeout', self.lockstep_timeout)
        if self.lockstep_timeout < 0.0:
            raise ValueError(f'lockstep_timeout = {self.lockstep_timeout!r}: must be >= 0 '
                             '(0: wait forever)')
        require_holds_nominal(self.system, self.limits)
        self.faults.check_tensions(self.limits.tension_min, self.limits.tension_max)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'PlantConfig':
        from tether_sim.faults import FaultConfig

        return cls(system=system_from_values(values), limits=limits_from_values(values),
                   control_period=values['control_period'],
                   initial_offset=tuple(values['initial_offset']), mode=values['mode'],
                   time_scale=values['time_scale'],
                   command_timeout=values['command_timeout'],
                   stop_after_steps=values['stop_after_steps'],
                   wait_for_subscribers=values['wait_for_subscribers'],
                   lockstep_timeout=values['lockstep_timeout'],
                   faults=FaultConfig.from_values(values))


def require_finite(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f'{name} = {value!r}: must be a finite number')


def require_positive(name: str, value: float) -> None:
    require_finite(name, value)
    if value <= 0.0:
        raise ValueError(f'{name} = {value!r}: must be > 0')


def require_holds_nominal(system: TetherSystem, limits: TensionLimits) -> None:
    """The band must contain the equilibrium tension, or no law can hold station."""
    nominal = system.nominal_tension_magnitude()
    if not limits.tension_min <= nominal <= limits.tension_max:
        raise ValueError(
            f'tension limits [{limits.tension_min!r}, {limits.tension_max!r}] N cannot hold '
            f'the nominal tension {nominal:.6g} N of the {system.equilibrium} equilibrium')


def system_from_values(values: Mapping[str, Any]) -> TetherSystem:
    return TetherSystem(orbit_radius=values['orbit_radius'],
                        gravitational_parameter=values['gravitational_parameter'],
                        subsatellite_mass=values['subsatellite_mass'],
                        nominal_length=values['nominal_length'],
                        equilibrium=values['equilibrium'])


def limits_from_values(values: Mapping[str, Any]) -> TensionLimits:
    return TensionLimits(tension_min=values['tension_min'], tension_max=values['tension_max'])


# --- values: coercion shared by nodes and the file loader ---------------------------------

def coerce(spec: ParamSpec, value: Any) -> Any:
    """Check a raw value against its spec; integers are accepted where floats are meant."""
    def number(v: Any, what: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f'{what} = {v!r}: must be a number')
        return float(v)

    if spec.kind == 'float':
        return number(value, spec.name)
    if spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'{spec.name} = {value!r}: must be an integer')
        return value
    if spec.kind == 'str':
        if not isinstance(value, str):
            raise ValueError(f'{spec.name} = {value!r}: must be a string')
        return value
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ValueError(f'{spec.name} = {value!r}: must be true or false')
        return value
    if spec.kind == 'float_array':
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise ValueError(f'{spec.name} = {value!r}: must be a list of numbers')
        return [number(v, f'{spec.name}[{i}]') for i, v in enumerate(value)]
    if spec.kind == 'str_array':
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) \
                or not all(isinstance(v, str) for v in value):
            raise ValueError(f'{spec.name} = {value!r}: must be a list of strings')
        return list(value)
    raise AssertionError(f'unknown parameter kind {spec.kind!r}')


def resolve(specs: Sequence[ParamSpec], given: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Defaults overridden by ``given``; any name in ``given`` not in ``specs`` is an error.

    A default of None means "not set" (an optional alternative, such as n_bar).
    """
    known = {s.name: s for s in specs}
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise ValueError(f'{where}: unknown parameter(s) {", ".join(unknown)}; '
                         f'known: {", ".join(sorted(known))}')
    return {name: coerce(s, given[name]) if name in given else s.default
            for name, s in known.items()}


def recorded_values(recorded: Mapping[str, Any], specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Resolve a node's full parameter set as fetched from it or recorded in a bag.

    The ROS client library adds its own parameters (use_sim_time, ...), which are dropped;
    None (NOT_SET) stands for an optional parameter left unset.
    """
    names = {s.name for s in specs}
    return resolve(specs, {k: v for k, v in recorded.items() if k in names and v is not None},
                   'recorded parameters')


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse a ROS 2 params file into ``{section: {name: value}}`` with clear errors."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ValueError(f'params file {str(p)!r}: cannot read it ({err.strerror})') from err
    try:
        doc = yaml.load(text, Loader=_RosYamlLoader)
    except yaml.YAMLError as err:  # one line: where and what, as the YAML parser says
        mark = getattr(err, 'problem_mark', None)
        where = '' if mark is None else f' at line {mark.line + 1}, column {mark.column + 1}'
        what = getattr(err, 'problem', None) or str(err).replace('\n', ' ')
        raise ValueError(f'params file {str(p)!r}: YAML syntax error{where}: {what}') from err
    if not isinstance(doc, dict):
        raise ValueError(f'params file {str(p)!r}: expected a mapping of node sections, '
                         f'got {type(doc).__name__}')
    sections: dict[str, dict[str, Any]] = {}
    for section, body in doc.items():
        if section not in (SHARED_SECTION,) + NODE_NAMES:
            raise ValueError(f'params file {str(p)!r}: unknown section {section!r}; '
                             f'expected {", ".join((SHARED_SECTION,) + NODE_NAMES)}')
        if not isinstance(body, dict) or set(body) != {ROS_PARAMETERS}:
            raise ValueError(f'params file {str(p)!r}: section {section!r} must contain '
                             f'exactly one key {ROS_PARAMETERS!r}')
        params = body[ROS_PARAMETERS] or {}
        if not isinstance(params, dict):
            raise ValueError(f'params file {str(p)!r}: {section}.{ROS_PARAMETERS} must be a '
                             'mapping of parameter names to values')
        for name, value in params.items():
            kinds = {type(v).__name__ for v in value} if isinstance(value, list) else set()
            if len(kinds) > 1:  # rcl refuses such a file ("Sequence should be of same type")
                raise ValueError(f'params file {str(p)!r}: {section}.{name} = {value!r} mixes '
                                 f'{" and ".join(sorted(kinds))}; ROS needs one type per list '
                                 '(write 0.0, not 0, in a list of floats)')
        sections[section] = params
    return sections


def node_values(sections: Mapping[str, Mapping[str, Any]], node: str,
                specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """What ``node`` sees: ``/**`` merged with its own section, resolved against ``specs``."""
    given = {**sections.get(SHARED_SECTION, {}), **sections.get(node, {})}
    return resolve(specs, given, f'node {node}')


def plant_values(path: str | Path) -> dict[str, Any]:
    return node_values(read_params_file(path), PLANT_NODE, SHARED_PARAMS + PLANT_PARAMS)


def load_plant_config(path: str | Path) -> PlantConfig:
    return PlantConfig.from_values(plant_values(path))


__all__ = ['EQUILIBRIA', 'MODES', 'ParamSpec', 'PlantConfig', 'TensionLimits',
           'SHARED_PARAMS', 'PLANT_PARAMS', 'FAULT_PARAMS', 'read_params_file', 'node_values',
           'load_plant_config', 'coerce', 'resolve']
