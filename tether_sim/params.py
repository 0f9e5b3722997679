"""The plant's parameters: the node's table (:data:`PLANT_PARAMS`, with the faults') and
:class:`PlantConfig`, which validates them; every refusal is a ConfigError naming
parameter, value and rule. The bounds beyond the physics' own are listed, with their
reasons, in the README ("Parameters")."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional

from tether_rig.checks import require_finite, require_positive
from tether_rig.errors import ConfigError
from tether_rig.names import MAX_SIM_TIME, MODES, PLANT_NODE, STATE_NAMES
from tether_rig.params import SHARED_PARAMS, ParamSpec, node_values, read_params_file
from tether_rig.sections import node_name
from tether_sim.faults import FAULT_PARAMS, FaultConfig
from tether_sim.model import TetherSystem, check_state

MIN_CONTROL_PERIOD = 1e-3  # [s]: the realtime loop ticks at most at 1 kHz
MAX_STEPS_PER_ORBIT = 1e7  # control periods per orbit: the offline tools keep every step
MIN_WALL_PERIOD, MAX_WALL_PERIOD = 1e-4, 1e6  # [s]: control_period / time_scale (realtime)
MAX_PLANT_RATE = 10_000.0  # [Hz] of simulation time: 0.1 ms physics steps
MAX_PRIORITY = 99  # SCHED_FIFO's range is 1..99 on Linux
NS_PER_S = 1_000_000_000

PLANT_RUNTIME_PARAMS = ('command_timeout', 'stop_after_steps')  # the rest: restart the plant
# The plant's own parameters (the node declares SHARED_PARAMS + PLANT_PARAMS).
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
    ParamSpec('wait_for_nodes', 'str_array', None,
              'and until each of these nodes (a name without a leading / is in the plant\'s '
              'namespace) subscribes to tether/state and tether/state_true: the states are '
              'volatile, and others may make the count first (tether-hil run and the launch '
              'file name the recorder); unset: none'),
    ParamSpec('lockstep_timeout', 'float', 10.0,
              'lockstep mode: once commands have come, a state unanswered for this long '
              '[s of wall time] is stepped under the fail-safe nominal tension, so a dead '
              'controller cannot hang the rig; 0 waits forever'),
    ParamSpec('command_seal', 'str', 'required',
              'required (obey only commands sealed with pairing_token by one controller '
              'instance) or off (the open bench: obey a command from any publisher; a second '
              'publisher on tether/tension_command still fails tether-hil run)'),
    ParamSpec('controller', 'str', 'rig',
              'what drives the plant, recorded for bag check: rig (the rig\'s own '
              'tether_controller) or external (a controller brought to the rig: the '
              'controller replay runs only if it declares one of the rig\'s laws)'),
) + FAULT_PARAMS
SEALS = ('required', 'off')  # command_seal
CONTROLLERS = ('rig', 'external')  # controller


@dataclass(frozen=True)
class TensionLimits:
    """Physical tension magnitude bounds; the tether can only pull (T <= 0)."""

    tension_min: float  # min of -T [N]
    tension_max: float  # max of -T [N]

    def __post_init__(self) -> None:
        require_finite('tension_min', self.tension_min)
        require_finite('tension_max', self.tension_max)
        if self.tension_min < 0.0:
            raise ConfigError(f'tension_min = {self.tension_min!r}: must be >= 0 '
                              '(a tether cannot push)')
        if self.tension_max <= self.tension_min:
            raise ConfigError(f'tension_max = {self.tension_max!r}: must be > tension_min '
                              f'= {self.tension_min!r}')

    def clamp(self, tension: float) -> tuple[float, bool]:
        """Clamp a command T [N] (negative = pulling) to the band; return (T, clamped)."""
        if not math.isfinite(tension):
            raise ConfigError(f'tension command {tension!r} is not finite')  # not a parameter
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
    wait_for_nodes: tuple[str, ...] = ()  # node names, relative to the plant's namespace
    lockstep_timeout: float = 10.0  # [s] of wall time; 0: wait forever
    faults: Optional[FaultConfig] = None  # None: no fault
    plant_rate: float = 0.0  # [Hz] of simulation time (realtime); 0: 1 / control_period
    realtime_priority: int = 50  # SCHED_FIFO priority of the realtime loop; 0: none
    command_seal: str = 'required'  # SEALS
    controller: str = 'rig'  # CONTROLLERS

    def __post_init__(self) -> None:
        if self.faults is None:
            object.__setattr__(self, 'faults', FaultConfig())
        elif not isinstance(self.faults, FaultConfig):
            raise ConfigError(f'faults = {self.faults!r}: must be a FaultConfig')
        require_positive('control_period', self.control_period)
        if self.control_period < MIN_CONTROL_PERIOD:
            raise ConfigError(f'control_period = {self.control_period!r} s: must be >= '
                              f'{MIN_CONTROL_PERIOD:g} s (the realtime loop ticks at most at '
                              '1 kHz, and the offline tools keep every step in memory)')
        if self.system.orbit_period / self.control_period > MAX_STEPS_PER_ORBIT:
            raise ConfigError(f'control_period = {self.control_period!r} s: must be >= '
                              f'{self.system.orbit_period / MAX_STEPS_PER_ORBIT:.6g} s, the '
                              f'orbit period / {MAX_STEPS_PER_ORBIT:g} (the offline tools keep '
                              'every step in memory: more steps would take gigabytes an orbit)')
        if self.control_period > self.system.orbit_period:
            raise ConfigError(f'control_period = {self.control_period!r} s: must be <= one '
                              f'orbit period ({self.system.orbit_period:.6g} s): a tension held '
                              'longer cannot control the libration, and one step would '
                              'integrate it all')
        if len(self.initial_offset) != len(STATE_NAMES):
            raise ConfigError(f'initial_offset = {list(self.initial_offset)!r}: needs '
                              f'{len(STATE_NAMES)} numbers ({", ".join(STATE_NAMES)})')
        for name, value in zip(STATE_NAMES, self.initial_offset):
            require_finite(f'initial_offset[{name}]', value)
        start = tuple(x + dx for x, dx in zip(self.system.equilibrium_state(),
                                              self.initial_offset))
        try:
            check_state(start, 'initial state (equilibrium + initial_offset)')
        except ValueError as err:  # a parameter's fault, so a ConfigError
            raise ConfigError(str(err)) from None
        check_clock(self.mode, self.control_period, self.time_scale)
        self._check_plant_rate()
        require_positive('command_timeout', self.command_timeout)
        if self.command_timeout > MAX_SIM_TIME:
            raise ConfigError(f'command_timeout = {self.command_timeout!r} s: must be <= '
                              f'{MAX_SIM_TIME:g} s (simulation time is int64 nanoseconds)')
        for name in ('stop_after_steps', 'wait_for_subscribers'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f'{name} = {value!r}: must be an integer >= 0')
        for name in self.wait_for_nodes:
            try:
                node_name(name)
            except ConfigError as err:
                raise ConfigError(f'wait_for_nodes: {err}') from None
        require_finite('lockstep_timeout', self.lockstep_timeout)
        if self.lockstep_timeout < 0.0:
            raise ConfigError(f'lockstep_timeout = {self.lockstep_timeout!r}: must be >= 0 '
                              '(0: wait forever)')
        for name, allowed in (('command_seal', SEALS), ('controller', CONTROLLERS)):
            if getattr(self, name) not in allowed:
                raise ConfigError(f'{name} = {getattr(self, name)!r}: must be one of '
                                  f'{", ".join(allowed)}')
        require_holds_nominal(self.system, self.limits)
        self.faults.check_tensions(self.limits.tension_min, self.limits.tension_max)

    def _check_plant_rate(self) -> None:
        rate, priority = self.plant_rate, self.realtime_priority
        if isinstance(priority, bool) or not isinstance(priority, int) \
                or not 0 <= priority <= MAX_PRIORITY:
            raise ConfigError(f'realtime_priority = {priority!r}: must be an integer in '
                              f'[0, {MAX_PRIORITY}] (a SCHED_FIFO priority; 0: none)')
        require_finite('plant_rate', rate)
        if rate == 0.0:
            return
        if self.mode != 'realtime':
            raise ConfigError(f'plant_rate = {rate!r}: must be 0 in {self.mode} mode (the '
                              'lockstep plant steps once per command); set mode: realtime')
        if not 1.0 / self.control_period <= rate <= MAX_PLANT_RATE:
            raise ConfigError(f'plant_rate = {rate!r} Hz: must be 0 or in '
                              f'[1/control_period = {1.0 / self.control_period:.6g}, '
                              f'{MAX_PLANT_RATE:g}] Hz (a physics step no longer than the '
                              'control period, and at least 0.1 ms)')
        wall = 1.0 / (rate * self.time_scale)
        if not MIN_WALL_PERIOD <= wall <= MAX_WALL_PERIOD:
            raise ConfigError(f'plant_rate = {rate!r} Hz: 1 / (plant_rate time_scale) = '
                              f'{wall:.6g} s must be in [{MIN_WALL_PERIOD:g}, '
                              f'{MAX_WALL_PERIOD:g}] s (the physics step\'s wall period)')
        for name, value in (('command_delay_periods', self.faults.delay_periods),
                            ('command_drop_probability', self.faults.drop_probability)):
            if value:
                raise ConfigError(f'{name} = {value!r}: must be 0 with plant_rate = {rate!r} '
                                  'Hz (the fault is defined per control period, and the '
                                  'physics steps are not control periods)')

    @property
    def physics_period(self) -> float:
        """One plant step [s of simulation time]: 1 / plant_rate, or the control period."""
        return 1.0 / self.plant_rate if self.plant_rate else self.control_period

    @property
    def step_ns(self) -> int:
        """One plant step in whole nanoseconds: the spacing of the state stamps."""
        return round(self.physics_period * NS_PER_S)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'PlantConfig':
        return cls(system=system_from_values(values), limits=limits_from_values(values),
                   control_period=values['control_period'],
                   initial_offset=tuple(values['initial_offset']), mode=values['mode'],
                   time_scale=values['time_scale'],
                   command_timeout=values['command_timeout'],
                   stop_after_steps=values['stop_after_steps'],
                   wait_for_subscribers=values['wait_for_subscribers'],
                   wait_for_nodes=tuple(values['wait_for_nodes'] or ()),
                   lockstep_timeout=values['lockstep_timeout'],
                   faults=FaultConfig.from_values(values),
                   plant_rate=values['plant_rate'],
                   realtime_priority=values['realtime_priority'],
                   command_seal=values['command_seal'], controller=values['controller'])


def check_clock(mode: str, control_period: float, time_scale: float) -> float:
    """Check ``mode`` and ``time_scale`` (the plant's and the controller's clock); return
    the realtime wall period ``control_period / time_scale`` [s]."""
    if mode not in MODES:
        raise ConfigError(f'mode = {mode!r}: must be one of {", ".join(MODES)}')
    require_positive('time_scale', time_scale)
    wall = control_period / time_scale
    if not MIN_WALL_PERIOD <= wall <= MAX_WALL_PERIOD:
        raise ConfigError(f'time_scale = {time_scale!r}: control_period / time_scale = '
                          f'{wall:.6g} s must be in [{MIN_WALL_PERIOD:g}, '
                          f'{MAX_WALL_PERIOD:g}] s (the realtime step period: faster is a '
                          'busy loop the rig cannot keep, slower is not a realtime run)')
    return wall


def require_holds_nominal(system: TetherSystem, limits: TensionLimits) -> None:
    """The band must contain the equilibrium tension, or no law can hold station."""
    nominal = system.nominal_tension_magnitude()
    if not limits.tension_min <= nominal <= limits.tension_max:
        raise ConfigError(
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


def plant_values(path: str | Path) -> dict[str, Any]:
    return node_values(read_params_file(path), PLANT_NODE, SHARED_PARAMS + PLANT_PARAMS)


def load_plant_config(path: str | Path) -> PlantConfig:
    return PlantConfig.from_values(plant_values(path))


__all__ = ['PLANT_PARAMS', 'MODES', 'SEALS', 'CONTROLLERS',
           'MIN_CONTROL_PERIOD', 'MAX_STEPS_PER_ORBIT', 'MAX_PLANT_RATE',
           'PlantConfig', 'TensionLimits', 'check_clock', 'plant_values', 'load_plant_config',
           'require_holds_nominal', 'system_from_values', 'limits_from_values']
