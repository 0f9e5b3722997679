"""Controller parameters: the ``tether_controller`` section of a params file, validated.

The table (names, types, defaults) is ``tether_rig.params.CONTROLLER_PARAMS``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

from tether_rig.checks import require_finite
from tether_rig.errors import ConfigError
from tether_rig.names import CONTROLLER_NODE
from tether_rig.params import (DEFAULT_DECAY_PER_ORBIT, DEFAULT_N_BAR_MAX, DEFAULT_POLES,
                               DEFAULT_PUMP, DEFAULT_PUMP_POLES, DEFAULT_RUPP,
                               DEFAULT_SCHEDULE_FRACTION,
                               DEFAULT_SETTLE_POLES, node_values, read_params_file)
from tether_sim.model import TetherSystem
from tether_sim.params import (TensionLimits, limits_from_values, require_holds_nominal,
                               system_from_values)

LAWS = ('centre_manifold', 'linear', 'rupp', 'scheduled', 'pump')
MANIFOLD_LAWS = ('centre_manifold', 'scheduled')  # laws with u~ != 0 and free m_bar, p_bar

# The laws that use each parameter. Set for another law to anything but its default (None,
# or 0 for m_bar and p_bar) it is refused, as it would be silently ignored (like k1..k4
# beside closed_loop_poles); linear keeps accepting (and ignoring) n_bar, decay_per_orbit,
# m_bar and p_bar, as it always has.
USED_BY = {  # ControllerConfig field -> laws
    'gains': ('centre_manifold', 'linear', 'scheduled', 'pump'),
    'closed_loop_poles': ('centre_manifold', 'linear', 'scheduled', 'pump'),
    'n_bar': ('centre_manifold', 'linear'),
    'decay_per_orbit': ('centre_manifold', 'linear'),
    'rupp_a': ('rupp',),
    'rupp_b': ('rupp',),
    'schedule_fraction': ('scheduled',),
    'n_bar_max': ('scheduled',),
    'pump_gain': ('pump',),
    'pump_phase': ('pump',),
    'pump_on_amplitude': ('pump',),
    'pump_off_amplitude': ('pump',),
    'pump_settle_poles': ('pump',),
    'm_bar': ('centre_manifold', 'linear', 'scheduled'),
    'p_bar': ('centre_manifold', 'linear', 'scheduled'),
}
WHY_UNUSED = {
    'rupp': 'its K is (0, 0, rupp_a Omega^2, rupp_b Omega) and u~ = 0',
    'scheduled': 'n_bar follows the amplitude, up to n_bar_max',
    'pump': 'the linear law of eq. (7) plus the pump forcing, u~ = 0',
}


def check_poles(name: str, poles: tuple[float, ...]) -> None:
    """Four finite negative poles [Omega], or ConfigError naming ``name``."""
    if len(poles) != 4:
        raise ConfigError(f'{name} = {list(poles)!r}: needs 4 values')
    for i, p in enumerate(poles):
        require_finite(f'{name}[{i}]', p)
        if p >= 0.0:
            raise ConfigError(f'{name}[{i}] = {p!r}: must be < 0 (A^- must be Hurwitz)')


@dataclass(frozen=True)
class ControllerConfig:
    """The law's configuration, validated before any derivation."""

    system: TetherSystem
    limits: TensionLimits
    law: str = 'centre_manifold'
    gains: Optional[tuple[float, float, float, float]] = None  # (K1, K2, K3, K4)
    closed_loop_poles: Optional[tuple[float, ...]] = None  # [Omega]
    m_bar: float = 0.0
    n_bar: Optional[float] = None
    p_bar: float = 0.0
    decay_per_orbit: Optional[float] = None  # [rad^-2 / orbit]
    rupp_a: Optional[float] = None  # [-], law rupp
    rupp_b: Optional[float] = None  # [-], law rupp
    schedule_fraction: Optional[float] = None  # (0, 1], law scheduled
    n_bar_max: Optional[float] = None  # [s^2/rad], law scheduled
    pump_gain: Optional[float] = None  # [-] > 0: F = pump_gain m u, law pump
    pump_phase: Optional[float] = None  # delta [rad] in [-pi, pi], law pump
    pump_on_amplitude: Optional[float] = None  # A_on [rad], law pump
    pump_off_amplitude: Optional[float] = None  # A_off [rad], 0 < A_off < A_on, law pump
    pump_settle_poles: Optional[tuple[float, ...]] = None  # [Omega], law pump

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ConfigError(f'law = {self.law!r}: must be one of {", ".join(LAWS)}')
        self._refuse_unused()
        if self.gains is not None and self.closed_loop_poles is not None:
            raise ConfigError('k1..k4 and closed_loop_poles are both set: give one of them')
        if self.gains is not None:
            for i, k in enumerate(self.gains, start=1):
                require_finite(f'k{i}', k)
        if self.closed_loop_poles is not None:
            check_poles('closed_loop_poles', self.closed_loop_poles)
        for name in ('m_bar', 'p_bar'):
            require_finite(name, getattr(self, name))
        if self.n_bar is not None:
            require_finite('n_bar', self.n_bar)
        if self.decay_per_orbit is not None:
            require_finite('decay_per_orbit', self.decay_per_orbit)
            if self.decay_per_orbit <= 0.0:
                raise ConfigError(f'decay_per_orbit = {self.decay_per_orbit!r}: must be > 0 '
                                  '(1/A^2 must grow for phi to decay)')
        if self.law == 'centre_manifold' and self.n_bar is not None \
                and self.decay_per_orbit is not None:
            raise ConfigError('n_bar and decay_per_orbit are both set: give one of them')
        for name in ('rupp_a', 'rupp_b'):
            if getattr(self, name) is not None:
                require_finite(name, getattr(self, name))  # Hurwitz is checked by derive
        if self.schedule_fraction is not None:
            require_finite('schedule_fraction', self.schedule_fraction)
            if not 0.0 < self.schedule_fraction <= 1.0:
                raise ConfigError(f'schedule_fraction = {self.schedule_fraction!r}: must be in '
                                  '(0, 1] (a share of the tension band)')
        if self.n_bar_max is not None:
            require_finite('n_bar_max', self.n_bar_max)
            if self.n_bar_max <= 0.0:
                raise ConfigError(f'n_bar_max = {self.n_bar_max!r}: must be > 0 (a bound on '
                                  '|n_bar|; the sign is the one that makes lambda < 0)')
        self._check_pump()
        require_holds_nominal(self.system, self.limits)

    def _check_pump(self) -> None:
        if self.pump_gain is not None:
            require_finite('pump_gain', self.pump_gain)
            if not self.pump_gain > 0.0:
                raise ConfigError(f'pump_gain = {self.pump_gain!r}: must be > 0 (the tension '
                                  'wave\'s amplitude in nominal tensions)')
        if self.pump_phase is not None:
            require_finite('pump_phase', self.pump_phase)
            if not -math.pi <= self.pump_phase <= math.pi:
                raise ConfigError(f'pump_phase = {self.pump_phase!r}: must be in [-pi, pi] '
                                  '[rad]')
        for name in ('pump_on_amplitude', 'pump_off_amplitude'):
            value = getattr(self, name)
            if value is not None:
                require_finite(name, value)
                if not 0.0 < value < 0.5 * math.pi:
                    raise ConfigError(f'{name} = {value!r}: must be in (0, pi/2) [rad] (an '
                                      'out-of-plane amplitude)')
        on, off = self.pump[2:]
        if self.law == 'pump' and not off < on:
            raise ConfigError(f'pump_off_amplitude = {off!r} must be < pump_on_amplitude = '
                              f'{on!r} [rad] (the pumping fades from A_on down to A_off)')
        if self.pump_settle_poles is not None:
            check_poles('pump_settle_poles', self.pump_settle_poles)

    def _refuse_unused(self) -> None:
        """A parameter the law does not use must stay unset (see ``USED_BY``)."""
        why = f' ({WHY_UNUSED[self.law]})' if self.law in WHY_UNUSED else ''
        for name, laws in USED_BY.items():
            value, unset = getattr(self, name), UNSET[name]
            if value != unset and self.law not in laws:
                shown = list(value) if isinstance(value, tuple) else value
                users = ', '.join(laws)
                rule = (f'not used by law {self.law!r}{why}; only by {users}: unset it'
                        if unset is None else
                        f'must be {unset:g} for law {self.law!r}{why}; only {users} use it')
                raise ConfigError(f'{"k1..k4" if name == "gains" else name} = {shown!r}: {rule}')

    @property
    def poles(self) -> tuple[float, ...]:
        """The poles to place when k1..k4 are not given (law pump's own by default: its
        pumping poles were chosen with its wave)."""
        if self.closed_loop_poles is not None:
            return self.closed_loop_poles
        return DEFAULT_PUMP_POLES if self.law == 'pump' else DEFAULT_POLES

    @property
    def target_decay(self) -> Optional[float]:
        """decay_per_orbit to solve n_bar for, or None when n_bar is given."""
        if self.n_bar is not None:
            return None
        return self.decay_per_orbit if self.decay_per_orbit is not None \
            else DEFAULT_DECAY_PER_ORBIT

    def with_law(self, law: str, **changes: Any) -> 'ControllerConfig':
        """This configuration under ``law``, the parameters ``law`` does not use unset,
        then ``changes`` applied (all validated again)."""
        cleared: dict[str, Any] = {name: UNSET[name] for name, laws in USED_BY.items()
                                   if law not in laws}
        return dataclasses.replace(self, law=law, **(cleared | changes))

    @property
    def rupp(self) -> tuple[float, float]:
        """(a, b) of the Rupp law, defaults filled in."""
        return (DEFAULT_RUPP[0] if self.rupp_a is None else self.rupp_a,
                DEFAULT_RUPP[1] if self.rupp_b is None else self.rupp_b)

    @property
    def schedule(self) -> tuple[float, float]:
        """(schedule_fraction, n_bar_max) of the scheduled law, defaults filled in."""
        return (DEFAULT_SCHEDULE_FRACTION if self.schedule_fraction is None
                else self.schedule_fraction,
                DEFAULT_N_BAR_MAX if self.n_bar_max is None else self.n_bar_max)

    @property
    def pump(self) -> tuple[float, float, float, float]:
        """(pump_gain, pump_phase, pump_on_amplitude, pump_off_amplitude) of law pump,
        defaults filled in."""
        return tuple(d if v is None else v for v, d in zip(
            (self.pump_gain, self.pump_phase, self.pump_on_amplitude,
             self.pump_off_amplitude), DEFAULT_PUMP))

    @property
    def settle_poles(self) -> tuple[float, ...]:
        """The settling poles of law pump [Omega], default filled in."""
        return (DEFAULT_SETTLE_POLES if self.pump_settle_poles is None
                else self.pump_settle_poles)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'ControllerConfig':
        ks = [values[f'k{i}'] for i in range(1, 5)]
        if any(k is not None for k in ks) and any(k is None for k in ks):
            missing = [f'k{i}' for i, k in enumerate(ks, start=1) if k is None]
            raise ConfigError(f'k1..k4 must be given together: {", ".join(missing)} missing')
        poles = values['closed_loop_poles']
        return cls(system=system_from_values(values), limits=limits_from_values(values),
                   law=values['law'],
                   gains=None if ks[0] is None else tuple(ks),
                   closed_loop_poles=None if poles is None else tuple(poles),
                   m_bar=values['m_bar'], n_bar=values['n_bar'], p_bar=values['p_bar'],
                   decay_per_orbit=values['decay_per_orbit'],
                   rupp_a=values['rupp_a'], rupp_b=values['rupp_b'],
                   schedule_fraction=values['schedule_fraction'],
                   n_bar_max=values['n_bar_max'], pump_gain=values['pump_gain'],
                   pump_phase=values['pump_phase'],
                   pump_on_amplitude=values['pump_on_amplitude'],
                   pump_off_amplitude=values['pump_off_amplitude'],
                   pump_settle_poles=None if values['pump_settle_poles'] is None
                   else tuple(values['pump_settle_poles']))


# each field's unset value: its default (None, or 0.0 for m_bar and p_bar); see USED_BY
UNSET = {f.name: f.default for f in dataclasses.fields(ControllerConfig)}


def controller_values(path: str | Path) -> dict[str, Any]:
    return node_values(read_params_file(path), CONTROLLER_NODE)


def load_controller_config(path: str | Path) -> ControllerConfig:
    return ControllerConfig.from_values(controller_values(path))
