"""Controller parameters: the node's table (:data:`CONTROLLER_PARAMS`), the laws'
defaults and :class:`ControllerConfig`, which validates them (README "Parameters")."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Optional

from tether_rig.checks import require_finite
from tether_rig.errors import ConfigError
from tether_rig.names import CONTROLLER_NODE
from tether_rig.params import SHARED_PARAMS, ParamSpec, node_values, read_params_file
from tether_sim.model import TetherSystem
from tether_sim.params import (TensionLimits, limits_from_values, require_holds_nominal,
                               system_from_values)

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


class MpcSettings(NamedTuple):
    """Law mpc's parameters (tether_controller/law/mpc.py), defaults filled in."""

    replan_periods: int  # re-solve every this many control periods
    target_deg: float  # the amplitude the plan reaches [deg], inside the 1 deg box
    max_orbits: float  # the first search gives up beyond this horizon [orbits]
    max_iter: int  # IPOPT iterations per re-solve
    box_fraction: float  # share of the in-plane terminal box the plan ends in


# law mpc: re-planned every 20 periods (100 s at the default's 5 s), to 0.97 deg and half the
# in-plane box (margins inside the terminal box for the linear law that follows), its first
# search up to 3 orbits
DEFAULT_MPC = MpcSettings(replan_periods=20, target_deg=0.97, max_orbits=3.0, max_iter=100,
                          box_fraction=0.5)

CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('law', 'str', 'centre_manifold',
              'centre_manifold (Ji & Gao), linear (the linear part alone, u~ = 0), rupp '
              '(length/length-rate baseline), scheduled (n_bar scheduled on the amplitude) or '
              'pump (the tether reeled at twice the libration frequency, phase-locked to phi) '
              'or mpc (the time-optimal problem re-solved from the measured state)'),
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
    ParamSpec('pump_shape', 'str', None,
              'law pump: the wave, sine (F cos(2s - delta), F = pump_gain T*) or pulse (the '
              'band-aware one: pulses to the band\'s limits, a duty cycle that keeps the mean '
              'at T*; pump_gain the share of the room each side of T*, in (0, 1], default 1); '
              'default sine'),
    ParamSpec('pump_settle_poles', 'float_array', None,
              'law pump: four negative real poles of A^- [Omega] of the settling gains, used '
              'as the pumping fades; default '
              + ', '.join(f'{p:g}' for p in DEFAULT_SETTLE_POLES)),
    ParamSpec('mpc_replan_periods', 'int', None,
              'law mpc: re-solve the time-optimal problem from the measured state every this '
              f'many control periods, >= 1; default {DEFAULT_MPC.replan_periods}'),
    ParamSpec('mpc_target_deg', 'float', None,
              'law mpc: the out-of-plane amplitude its plan reaches [deg], in (0, 1] (inside '
              f'the terminal box); default {DEFAULT_MPC.target_deg:g}'),
    ParamSpec('mpc_max_orbits', 'float', None,
              'law mpc: the longest horizon its first search tries [orbits], > 0; default '
              f'{DEFAULT_MPC.max_orbits:g}'),
    ParamSpec('mpc_box_fraction', 'float', None,
              'law mpc: the share of the in-plane terminal box (theta~, omega_theta, l~, v) '
              'its plan ends in, in (0, 1]; default '
              f'{DEFAULT_MPC.box_fraction:g}'),
    ParamSpec('mpc_max_iter', 'int', None,
              'law mpc: IPOPT iterations per re-solve (the first search: optimal\'s 500), '
              '>= 1; default '
              f'{DEFAULT_MPC.max_iter}'),
)

LAWS = ('centre_manifold', 'linear', 'rupp', 'scheduled', 'pump', 'mpc')
PUMP_SHAPES = ('sine', 'pulse')  # law pump's waves (tether_controller/law/pump.py)
MAX_MANIFOLD_SCALE = 1e6  # m_bar Omega, n_bar Omega^2, p_bar Omega^2 / l*: the bound
# of ControllerConfig._check_manifold_scale
MANIFOLD_LAWS = ('centre_manifold', 'scheduled')  # laws with u~ != 0 and free m_bar, p_bar

# The laws that use each parameter. Set for another law to anything but its default (None,
# or 0 for m_bar and p_bar) it is refused, as it would be silently ignored (like k1..k4
# beside closed_loop_poles); linear keeps accepting (and ignoring) n_bar, decay_per_orbit,
# m_bar and p_bar, as it always has.
USED_BY = {  # ControllerConfig field -> laws
    'gains': ('centre_manifold', 'linear', 'scheduled', 'pump', 'mpc'),
    'closed_loop_poles': ('centre_manifold', 'linear', 'scheduled', 'pump', 'mpc'),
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
    'pump_shape': ('pump',),
    'mpc_replan_periods': ('mpc',),
    'mpc_target_deg': ('mpc',),
    'mpc_max_orbits': ('mpc',),
    'mpc_max_iter': ('mpc',),
    'mpc_box_fraction': ('mpc',),
    'm_bar': ('centre_manifold', 'linear', 'scheduled'),
    'p_bar': ('centre_manifold', 'linear', 'scheduled'),
}
WHY_UNUSED = {
    'rupp': 'its K is (0, 0, rupp_a Omega^2, rupp_b Omega) and u~ = 0',
    'scheduled': 'n_bar follows the amplitude, up to n_bar_max',
    'pump': 'the linear law of eq. (7) plus the pump forcing, u~ = 0',
    'mpc': 'the time-optimal plan, then the linear law of eq. (7), u~ = 0',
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
    pump_shape: Optional[str] = None  # PUMP_SHAPES, law pump; None: sine
    mpc_replan_periods: Optional[int] = None  # law mpc (MpcSettings)
    mpc_target_deg: Optional[float] = None
    mpc_max_orbits: Optional[float] = None
    mpc_max_iter: Optional[int] = None
    mpc_box_fraction: Optional[float] = None
    control_period: float = 5.0  # [s] (shared): law mpc's hold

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
        self._check_manifold_scale()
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
        self._check_mpc()
        require_holds_nominal(self.system, self.limits)

    def _check_mpc(self) -> None:
        for name, low in (('mpc_replan_periods', 1), ('mpc_max_iter', 1)):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < low):
                raise ConfigError(f'{name} = {value!r}: must be an integer >= {low}')
        if self.mpc_box_fraction is not None:
            require_finite('mpc_box_fraction', self.mpc_box_fraction)
            if not 0.0 < self.mpc_box_fraction <= 1.0:
                raise ConfigError(f'mpc_box_fraction = {self.mpc_box_fraction!r}: must be in '
                                  '(0, 1] (a share of the terminal box)')
        if self.mpc_target_deg is not None:
            require_finite('mpc_target_deg', self.mpc_target_deg)
            if not 0.0 < self.mpc_target_deg <= 1.0:
                raise ConfigError(f'mpc_target_deg = {self.mpc_target_deg!r}: must be in (0, 1] '
                                  'deg (inside the terminal box)')
        if self.mpc_max_orbits is not None:
            require_finite('mpc_max_orbits', self.mpc_max_orbits)
            if not 0.0 < self.mpc_max_orbits <= 100.0:
                raise ConfigError(f'mpc_max_orbits = {self.mpc_max_orbits!r}: must be in '
                                  '(0, 100] orbits')

    def _check_manifold_scale(self) -> None:
        """The free manifold parameters in the units of the orbit (theta~ and l~ / l* per
        phi^2 at omega_phi = Omega phi) at most ``MAX_MANIFOLD_SCALE``: beyond it the law's
        quadratic terms leave float range (m_bar = 1e300), not a law any run can follow."""
        rate, length = self.system.orbit_rate, self.system.nominal_length
        for name, value, scale, unit in (
                ('m_bar', self.m_bar, rate, 'Omega'), ('n_bar', self.n_bar, rate ** 2, 'Omega^2'),
                ('p_bar', self.p_bar, rate ** 2 / length, 'Omega^2 / l*')):
            if value is not None and abs(value) * scale > MAX_MANIFOLD_SCALE:
                raise ConfigError(f'{name} = {value!r}: |{name}| {unit} must be at most '
                                  f'{MAX_MANIFOLD_SCALE:g} (here {abs(value) * scale:.3g}; '
                                  'the default law\'s n_bar gives 0.36)')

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
        if self.pump_shape is not None and self.pump_shape not in PUMP_SHAPES:
            raise ConfigError(f'pump_shape = {self.pump_shape!r}: must be one of '
                              f'{", ".join(PUMP_SHAPES)}')
        if self.pump_shape == 'pulse' and self.pump_gain is not None \
                and not self.pump_gain <= 1.0:
            raise ConfigError(f'pump_gain = {self.pump_gain!r}: must be in (0, 1] with '
                              'pump_shape pulse (the share of the band each side of T*)')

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
        if self.law == 'mpc':
            return DEFAULT_SETTLE_POLES  # its station keeping settles as pump's does
        return DEFAULT_PUMP_POLES if self.law == 'pump' else DEFAULT_POLES

    @property
    def target_decay_per_orbit(self) -> Optional[float]:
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
    def mpc(self) -> MpcSettings:
        """Law mpc's settings, defaults filled in."""
        return MpcSettings(*(d if v is None else v for v, d in zip(
            (self.mpc_replan_periods, self.mpc_target_deg, self.mpc_max_orbits,
             self.mpc_max_iter, self.mpc_box_fraction), DEFAULT_MPC)))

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
                   else tuple(values['pump_settle_poles']),
                   pump_shape=values['pump_shape'],
                   mpc_replan_periods=values['mpc_replan_periods'],
                   mpc_target_deg=values['mpc_target_deg'],
                   mpc_max_orbits=values['mpc_max_orbits'],
                   mpc_max_iter=values['mpc_max_iter'],
                   mpc_box_fraction=values['mpc_box_fraction'],
                   control_period=values['control_period'])


# each field's unset value: its default (None, or 0.0 for m_bar and p_bar); see USED_BY
UNSET = {f.name: f.default for f in dataclasses.fields(ControllerConfig)}


def controller_values(path: str | Path) -> dict[str, Any]:
    return node_values(read_params_file(path), CONTROLLER_NODE,
                       SHARED_PARAMS + CONTROLLER_PARAMS)


def load_controller_config(path: str | Path) -> ControllerConfig:
    return ControllerConfig.from_values(controller_values(path))
