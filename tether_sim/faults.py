"""Fault injection: the sensor model, the command path and scheduled faults (no ROS).

One implementation for the plant node and the offline simulator: :class:`tether_sim.plant.Plant`
owns a :class:`FaultInjector`, so a lockstep HIL run and ``tether-hil simulate`` with the same
parameters draw the same random numbers in the same order and stay equal bit for bit.

Sensor (per published state, channels in ``STATE_NAMES`` order)
    measured = q(true + bias + std * n), n ~ N(0, 1) from a generator seeded with
    ``(fault_seed, 0)``; q rounds to the nearest multiple of ``sensor_quantum`` (0: none).

Command path (once per control period, in this order)
    1. drop: with probability ``command_drop_probability`` (generator ``(fault_seed, 1)``,
       drawn every period) the command does not arrive;
    2. delay: what arrives is the command of ``command_delay_periods`` periods ago; until
       one has arrived, and over a dropped one, the last delivered command is held
       (zero-order hold; at the start the nominal tension ``-m u``);
    3. scheduled ``controller_silent t1 t2``: the delivered command is ignored and the
       fail-safe nominal tension is the target (the lockstep plant keeps stepping);
    4. actuator: first-order lag with time constant ``actuator_time_constant`` tau, exactly
       discretised for the period h (out += (1 - exp(-h / tau)) (target - out)), the change
       limited to ``actuator_rate_limit`` h; the integrator holds each period's output
       constant (ZOH), so the lag is sampled at the control period;
    5. scheduled ``tension_stuck T t1 t2``: the output is T [N] (T < 0 pulls), whatever
       was asked; the actuator continues from T afterwards;
    6. the tension band clamps the output.

Scheduled windows hold for the steps that start from a state stamped t with t1 <= t < t2
(simulation time [s]). In ROS params they are a string array, for example
``["controller_silent 100 200", "tension_stuck -30 300 400"]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from tether_rig.checks import require_finite
from tether_rig.errors import ConfigError, quote
from tether_rig.names import MAX_SIM_TIME
from tether_rig.params import ParamSpec
from tether_sim.model import STATE_NAMES

NS_PER_S = 1_000_000_000
# Bounds (ConfigError names the reason): the delay line holds one slot per period; x / q
# must stay finite for the quantiser; scheduled times are kept as int64 nanoseconds.
MAX_DELAY_PERIODS = 100_000  # 139 h at the default 5 s period
MIN_QUANTUM = 1e-9  # in each channel's SI unit (rad, rad/s, m, m/s)
MAX_SENSOR_ERROR = 1e12  # |bias|, noise std: far beyond any state, keeps x / q finite
MAX_SEED = 2 ** 63  # fault_seed is a ROS integer (int64), >= 0
SILENT, STUCK = 'controller_silent', 'tension_stuck'
SCHEDULED_KINDS = {SILENT: 't_start t_end', STUCK: 'T t_start t_end'}
ZEROS = (0.0,) * len(STATE_NAMES)
# events of one control period, reported by FaultInjector.command_path and counted
DROPPED, HELD, SILENCED, STUCK_EVENT, RATE_LIMITED = (
    'dropped', 'held', 'silent', 'stuck', 'rate_limited')
EVENTS = (DROPPED, HELD, SILENCED, STUCK_EVENT, RATE_LIMITED)

# The plant's fault parameters (part of its table); the defaults inject nothing.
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


@dataclass(frozen=True)
class ScheduledFault:
    """One entry of ``scheduled_faults``: a fault active for start <= t < end [s]."""

    kind: str  # one of SCHEDULED_KINDS
    start: float  # t1 [s] of simulation time
    end: float  # t2 [s]
    tension: Optional[float] = None  # T [N] of tension_stuck (negative pulls)

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULED_KINDS:
            raise ConfigError(f'scheduled fault kind {self.kind!r}: must be one of '
                              f'{", ".join(SCHEDULED_KINDS)}')
        if not (math.isfinite(self.start) and math.isfinite(self.end)
                and 0.0 <= self.start < self.end):
            raise ConfigError(f'{self.kind} from {self.start!r} to {self.end!r} s: needs '
                              '0 <= t_start < t_end, finite')
        if self.end > MAX_SIM_TIME:
            raise ConfigError(f'{self.kind} until {self.end!r} s: must end by '
                              f'{MAX_SIM_TIME:g} s (simulation time is int64 nanoseconds)')
        if (self.kind == STUCK) != (self.tension is not None):
            raise ConfigError(f'{self.kind}: a tension goes with tension_stuck only')
        if self.tension is not None and not math.isfinite(self.tension):
            raise ConfigError(f'tension_stuck T = {self.tension!r} N: must be finite')

    @classmethod
    def parse(cls, text: str, where: str = 'scheduled_faults') -> 'ScheduledFault':
        """``'controller_silent t1 t2'`` or ``'tension_stuck T t1 t2'`` (N, s)."""
        words = str(text).split()
        usage = ' or '.join(f"'{k} {a}'" for k, a in SCHEDULED_KINDS.items())
        if not words or words[0] not in SCHEDULED_KINDS \
                or len(words) != 1 + len(SCHEDULED_KINDS[words[0]].split()):
            raise ConfigError(f'{where} = {quote(text)}: expected {usage} (T [N], times [s] of '
                              'simulation time)')
        try:
            numbers = [float(w) for w in words[1:]]
        except ValueError:
            raise ConfigError(f'{where} = {quote(text)}: {", ".join(words[1:])} must be numbers '
                              f'({usage})') from None
        try:
            if words[0] == STUCK:
                return cls(STUCK, numbers[1], numbers[2], numbers[0])
            return cls(SILENT, numbers[0], numbers[1])
        except ValueError as err:
            raise ConfigError(f'{where} = {quote(text)}: {err}') from None

    def text(self) -> str:
        head = self.kind if self.tension is None else f'{self.kind} {self.tension:g}'
        return f'{head} {self.start:g} {self.end:g}'


@dataclass(frozen=True)
class FaultConfig:
    """What the plant injects; the defaults inject nothing."""

    sensor_bias: tuple[float, ...] = ZEROS  # added, STATE_NAMES order, SI units
    sensor_noise_std: tuple[float, ...] = ZEROS  # white noise std, >= 0
    sensor_quantum: tuple[float, ...] = ZEROS  # quantisation step, >= 0 (0: none)
    seed: int = 0  # fault_seed
    delay_periods: int = 0  # command_delay_periods, >= 0
    drop_probability: float = 0.0  # command_drop_probability in [0, 1)
    actuator_time_constant: float = 0.0  # tau [s], >= 0 (0: no lag)
    actuator_rate_limit: float = 0.0  # [N/s], >= 0 (0: unlimited)
    schedule: tuple[ScheduledFault, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in ('sensor_bias', 'sensor_noise_std', 'sensor_quantum'):
            values = getattr(self, name)
            if len(values) != len(STATE_NAMES):
                raise ConfigError(f'{name} = {list(values)!r}: needs {len(STATE_NAMES)} numbers '
                                  f'({", ".join(STATE_NAMES)})')
            for channel, value in zip(STATE_NAMES, values):
                require_finite(f'{name}[{channel}]', value)
                if name != 'sensor_bias' and value < 0.0:
                    raise ConfigError(f'{name}[{channel}] = {value!r}: must be >= 0')
                if name != 'sensor_quantum' and abs(value) > MAX_SENSOR_ERROR:
                    raise ConfigError(f'{name}[{channel}] = {value!r}: must be within '
                                      f'+-{MAX_SENSOR_ERROR:g} (far beyond any state; keeps '
                                      'the measured state and x / sensor_quantum finite)')
                if name == 'sensor_quantum' and 0.0 < value < MIN_QUANTUM:
                    raise ConfigError(f'{name}[{channel}] = {value!r}: must be 0 (none) or >= '
                                      f'{MIN_QUANTUM:g} (x / q must not overflow)')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) \
                or not 0 <= self.seed < MAX_SEED:
            raise ConfigError(f'fault_seed = {self.seed!r}: must be an integer in [0, 2^63) '
                              '(a ROS int64)')
        if isinstance(self.delay_periods, bool) or not isinstance(self.delay_periods, int) \
                or not 0 <= self.delay_periods <= MAX_DELAY_PERIODS:
            raise ConfigError(f'command_delay_periods = {self.delay_periods!r}: must be an '
                              f'integer in [0, {MAX_DELAY_PERIODS}] (the delay line keeps one '
                              'command per period in memory)')
        p = require_finite('command_drop_probability', self.drop_probability)
        if not 0.0 <= p < 1.0:
            raise ConfigError(f'command_drop_probability = {p!r}: must be in [0, 1) (1 would '
                              'lose every command)')
        for name in ('actuator_time_constant', 'actuator_rate_limit'):
            if require_finite(name, getattr(self, name)) < 0.0:
                raise ConfigError(f'{name} = {getattr(self, name)!r}: must be >= 0 (0: none)')
        for kind in SCHEDULED_KINDS:
            windows = sorted((f.start, f.end, f.text()) for f in self.schedule if f.kind == kind)
            for (_, end, first), (start, _, second) in zip(windows, windows[1:]):
                if start < end:
                    raise ConfigError(f'scheduled_faults: {first!r} and {second!r} overlap')

    @classmethod
    def from_values(cls, values) -> 'FaultConfig':
        """From the plant's parameter values (names of ``FAULT_PARAMS``)."""
        entries = values['scheduled_faults'] or ()
        return cls(sensor_bias=tuple(values['sensor_bias']),
                   sensor_noise_std=tuple(values['sensor_noise_std']),
                   sensor_quantum=tuple(values['sensor_quantum']),
                   seed=values['fault_seed'],
                   delay_periods=values['command_delay_periods'],
                   drop_probability=values['command_drop_probability'],
                   actuator_time_constant=values['actuator_time_constant'],
                   actuator_rate_limit=values['actuator_rate_limit'],
                   schedule=tuple(ScheduledFault.parse(e, f'scheduled_faults[{i}]')
                                  for i, e in enumerate(entries)))

    def check_tensions(self, tension_min: float, tension_max: float) -> None:
        """A stuck tension must be one the actuator can produce: -T in the band."""
        for f in self.schedule:
            if f.tension is not None and not tension_min <= -f.tension <= tension_max:
                raise ConfigError(f'scheduled_faults {f.text()!r}: -T = {-f.tension:g} N is '
                                  f'outside the tension band [{tension_min:g}, '
                                  f'{tension_max:g}] N (T < 0 pulls)')

    @property
    def sensor_faults(self) -> bool:
        return any(self.sensor_bias) or any(self.sensor_noise_std) or any(self.sensor_quantum)

    @property
    def command_faults(self) -> bool:
        return bool(self.delay_periods or self.drop_probability or self.actuator_time_constant
                    or self.actuator_rate_limit or self.schedule)

    def active(self) -> list[str]:
        """Names of the configured faults (empty: a nominal rig)."""
        out = [name for name, on in (
            ('sensor bias', any(self.sensor_bias)), ('sensor noise', any(self.sensor_noise_std)),
            ('quantisation', any(self.sensor_quantum)),
            (f'delay {self.delay_periods} period(s)', self.delay_periods > 0),
            (f'drops p = {self.drop_probability:g}', self.drop_probability > 0.0),
            (f'actuator lag tau = {self.actuator_time_constant:g} s',
             self.actuator_time_constant > 0.0),
            (f'rate limit {self.actuator_rate_limit:g} N/s', self.actuator_rate_limit > 0.0))
            if on]
        return out + [f.text() for f in self.schedule]


NO_EVENTS: frozenset = frozenset()
# Periods of random numbers a row draws at once: one call for k periods gives the numbers of
# k calls in the same order (numpy's Generator), so the streams do not depend on it.
RANDOM_BLOCK = 64


def _generator(seed: int, stream: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, stream])))


class FaultBank:
    """The injected faults of n runs at once, run i under ``faults[i]`` (module docstring).

    The array form of the model: :class:`FaultInjector`, which the plant owns, is the bank
    of one run, so a batch row (``tether_hil.offline.batch``) goes through the same operations and
    draws the same random numbers as the plant with that row's configuration, bit for bit.
    Each row keeps its own generators (seeded with its ``fault_seed``); the rows share the
    period, the band and ``scheduled_faults``. ``nominal_tension``: T = -m u [N], a number
    or one per row (the rows may simulate different systems).
    """

    def __init__(self, faults: Sequence[FaultConfig], period_ns: int, nominal_tension,
                 limits) -> None:
        self.faults = tuple(faults)
        n = len(self.faults)
        if not n or any(f.schedule != self.faults[0].schedule for f in self.faults):
            raise ConfigError('FaultBank: needs at least one row, and the rows must share '
                              'scheduled_faults')
        self.period_ns = period_ns
        self.limits = limits  # a TensionLimits (clamp)
        self.nominal_tension = np.broadcast_to(np.asarray(nominal_tension, dtype=float),
                                               (n,)).copy()
        self.bias, self.std, self.quantum = (np.array([getattr(f, name) for f in self.faults],
                                                      dtype=float).reshape(n, len(STATE_NAMES))
                                             for name in ('sensor_bias', 'sensor_noise_std',
                                                          'sensor_quantum'))
        self.sensor = np.array([f.sensor_faults for f in self.faults], dtype=bool)
        self.command = np.array([f.command_faults for f in self.faults], dtype=bool)
        self.drop_probability = np.array([f.drop_probability for f in self.faults])
        self.delay = np.array([f.delay_periods for f in self.faults], dtype=np.intp)
        h = period_ns / NS_PER_S
        # per row in Python floats, as the scalar model computes them (libm's expm1)
        self.lag = np.array([-math.expm1(-h / f.actuator_time_constant)
                             if f.actuator_time_constant else 0.0 for f in self.faults])
        self.has_lag = np.array([f.actuator_time_constant > 0.0 for f in self.faults])
        self.max_change = np.array([f.actuator_rate_limit * h for f in self.faults])
        self.has_rate_limit = np.array([f.actuator_rate_limit > 0.0 for f in self.faults])
        self._windows = tuple((round(f.start * NS_PER_S), round(f.end * NS_PER_S), f)
                              for f in self.faults[0].schedule)
        self._sensor_rngs = [_generator(f.seed, 0) if any(f.sensor_noise_std) else None
                             for f in self.faults]
        self._drop_rngs = [_generator(f.seed, 1) if f.drop_probability > 0.0 else None
                           for f in self.faults]
        self._noise = np.zeros((n, 0, len(STATE_NAMES)))  # drawn, not yet used: (n, k, 6)
        self._draws = np.zeros((n, 0))  # the same for the drops: (n, k)
        # the delay line: command of period k in slot k % length, and whether it arrived
        length = int(self.delay.max()) + 1
        self._line = np.zeros((n, length))
        self._arrived = np.zeros((n, length), dtype=bool)
        self._period = 0  # command_path calls so far
        self._delivered = self.nominal_tension.copy()  # last command through drop and delay
        self._output = self.nominal_tension.copy()  # actuator output T [N]
        self.counts = {event: np.zeros(n, dtype=np.int64) for event in EVENTS}

    @property
    def size(self) -> int:
        return len(self.faults)

    def take(self, keep: np.ndarray) -> 'FaultBank':
        """The bank of the rows ``keep`` (indices or a mask), in that order, with their
        state: each row goes on as it would have."""
        rows = np.arange(self.size)[keep]
        out = object.__new__(FaultBank)
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray) and value.shape[:1] == (self.size,):
                value = value[rows]
            elif isinstance(value, list):
                value = [value[i] for i in rows]
            elif name == 'faults':
                value = tuple(value[i] for i in rows)
            elif name == 'counts':
                value = {event: c[rows] for event, c in value.items()}
            setattr(out, name, value)
        return out

    @staticmethod
    def _draw(rngs: list, buffer: np.ndarray, draw) -> tuple[np.ndarray, np.ndarray]:
        """(this period's numbers, the buffer left): RANDOM_BLOCK more when it runs out."""
        if buffer.shape[1] == 0:
            buffer = np.zeros(buffer.shape[:1] + (RANDOM_BLOCK,) + buffer.shape[2:])
            for i, rng in enumerate(rngs):
                if rng is not None:
                    buffer[i] = draw(rng)
        return buffer[:, 0], buffer[:, 1:]

    def measure(self, state: Sequence[np.ndarray]) -> tuple:
        """The published states for the true ``state`` (six arrays of n); every noisy row
        draws once per call."""
        if not self.sensor.any():
            return tuple(state)
        noise, self._noise = self._draw(self._sensor_rngs, self._noise, lambda rng: (
            rng.standard_normal((RANDOM_BLOCK, len(STATE_NAMES)))))
        x = np.column_stack(state)  # (n, 6): every channel in one operation
        y = x + self.bias + self.std * noise
        if self.quantum.any():
            with np.errstate(divide='ignore', invalid='ignore'):
                y = np.where(self.quantum > 0.0, np.floor(y / self.quantum + 0.5)
                             * self.quantum, y)
        return tuple(np.ascontiguousarray(np.where(self.sensor[:, None], y, x).T))

    def scheduled(self, stamp_ns: int, kind: str) -> Optional[ScheduledFault]:
        for start, end, f in self._windows:
            if f.kind == kind and start <= stamp_ns < end:
                return f
        return None

    def command_path(self, requested: np.ndarray, stamp_ns: int
                     ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """(T held over the step from the states at ``stamp_ns`` [N], clamped, events: a
        mask of the rows per event of EVENTS) for the commands ``requested`` (n,)."""
        requested = np.asarray(requested, dtype=float)
        lo, hi = -self.limits.tension_max, -self.limits.tension_min
        events = {}
        if self.command.any():
            arriving, arrived = requested, np.ones(self.size, dtype=bool)
            if self.drop_probability.any():
                draws, self._draws = self._draw(self._drop_rngs, self._draws,
                                                lambda rng: rng.random(RANDOM_BLOCK))
                events[DROPPED] = (self.drop_probability > 0.0) & (draws < self.drop_probability)
                arrived = ~events[DROPPED]
            if self.delay.any():
                rows, length = np.arange(self.size), self._line.shape[1]
                self._line[:, self._period % length] = arriving
                self._arrived[:, self._period % length] = arrived
                slot = (self._period - self.delay) % length
                arriving = self._line[rows, slot]
                arrived = self._arrived[rows, slot] & (self._period >= self.delay)
            events[HELD] = ~arrived
            self._delivered = np.where(arrived, arriving, self._delivered)
            target = self._delivered
            if self.scheduled(stamp_ns, SILENT) is not None:
                target = self.nominal_tension
                events[SILENCED] = np.ones(self.size, dtype=bool)
            output = np.where(self.has_lag, self._output + self.lag * (target - self._output),
                              target)
            if self.has_rate_limit.any():
                change = output - self._output
                events[RATE_LIMITED] = self.has_rate_limit & (np.abs(change) > self.max_change)
                output = np.where(events[RATE_LIMITED],
                                  self._output + np.copysign(self.max_change, change), output)
            stuck = self.scheduled(stamp_ns, STUCK)
            if stuck is not None:
                output = np.full(self.size, stuck.tension)
                events[STUCK_EVENT] = np.ones(self.size, dtype=bool)
            self._period += 1
        else:
            output = requested
        with np.errstate(invalid='ignore'):
            clamped = (output < lo) | (output > hi)
        applied = np.clip(output, lo, hi)
        self._output = applied
        for event, rows in events.items():
            self.counts[event] += rows
        return applied, clamped, events


class FaultInjector:
    """The faults of one run (the plant's), on floats: the :class:`FaultBank` of one row."""

    def __init__(self, faults: FaultConfig, period_ns: int, nominal_tension: float,
                 limits) -> None:
        self.faults = faults
        self.period_ns = period_ns
        self.nominal_tension = nominal_tension  # T = -m u [N], the fail-safe
        self.limits = limits  # a TensionLimits (clamp)
        self._bank = FaultBank([faults], period_ns, nominal_tension, limits)
        # what the configuration switches on, decided once: both calls run every period
        self._sensor, self._command = faults.sensor_faults, faults.command_faults

    @property
    def counts(self) -> dict[str, int]:
        return {event: int(c[0]) for event, c in self._bank.counts.items()}

    def measure(self, state: Sequence[float]) -> tuple:
        """The published state for the true ``state``; draws once per call when noisy."""
        if not self._sensor:
            return tuple(state)
        return tuple(float(y[0]) for y in self._bank.measure(
            tuple(np.array([float(x)]) for x in state)))

    def scheduled(self, stamp_ns: int, kind: str) -> Optional[ScheduledFault]:
        return self._bank.scheduled(stamp_ns, kind)

    def command_path(self, requested: float, stamp_ns: int) -> tuple[float, bool, frozenset]:
        """(T held over the step from the state at ``stamp_ns`` [N], clamped, events)."""
        if not self._command:  # the path reduces to the band's clamp
            applied, clamped = self.limits.clamp(requested)
            return applied, clamped, NO_EVENTS
        if not math.isfinite(requested):
            raise ConfigError(f'tension command {requested!r} is not finite')  # as clamp
        applied, clamped, events = self._bank.command_path(np.array([float(requested)]),
                                                           stamp_ns)
        return (float(applied[0]), bool(clamped[0]),
                frozenset(event for event, rows in events.items() if rows[0]))
