"""Controller parameters: the ``tether_controller`` section of a params file."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

from tether_sim.model import TetherSystem
from tether_sim.params import (CONTROLLER_NODE, SHARED_PARAMS, ParamSpec, TensionLimits,
                               limits_from_values, node_values, read_params_file,
                               require_finite, require_holds_nominal, system_from_values)

LAWS = ('centre_manifold', 'linear')
DEFAULT_POLES = (-1.0, -1.5, -2.0, -2.5)  # closed-loop in-plane poles [Omega]
DEFAULT_DECAY_PER_ORBIT = 40.0  # slope of 1/A^2 [rad^-2 per orbit]

CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('law', 'str', 'centre_manifold',
              'centre_manifold (Ji & Gao) or linear (the linear part alone, u~ = 0)'),
    ParamSpec('k1', 'float', None, 'K1 [1/s^2] of eq. (7), on theta~; unset: use poles'),
    ParamSpec('k2', 'float', None, 'K2 [1/s] of eq. (7), on omega_theta'),
    ParamSpec('k3', 'float', None, 'K3 [1/s^2] of eq. (7), on l~ = l - l*'),
    ParamSpec('k4', 'float', None, 'K4 [1/s] of eq. (7), on v'),
    ParamSpec('closed_loop_poles', 'float_array', None,
              'four negative real poles of A^- [Omega], instead of k1..k4; default '
              + ', '.join(f'{p:g}' for p in DEFAULT_POLES) + ' when neither is set'),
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
)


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

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f'law = {self.law!r}: must be one of {", ".join(LAWS)}')
        if self.gains is not None and self.closed_loop_poles is not None:
            raise ValueError('k1..k4 and closed_loop_poles are both set: give one of them')
        if self.gains is not None:
            for i, k in enumerate(self.gains, start=1):
                require_finite(f'k{i}', k)
        if self.closed_loop_poles is not None:
            poles = self.closed_loop_poles
            if len(poles) != 4:
                raise ValueError(f'closed_loop_poles = {list(poles)!r}: needs 4 values')
            for i, p in enumerate(poles):
                require_finite(f'closed_loop_poles[{i}]', p)
                if p >= 0.0:
                    raise ValueError(f'closed_loop_poles[{i}] = {p!r}: must be < 0 '
                                     '(A^- must be Hurwitz)')
        for name in ('m_bar', 'p_bar'):
            require_finite(name, getattr(self, name))
        if self.n_bar is not None:
            require_finite('n_bar', self.n_bar)
        if self.decay_per_orbit is not None:
            require_finite('decay_per_orbit', self.decay_per_orbit)
            if self.decay_per_orbit <= 0.0:
                raise ValueError(f'decay_per_orbit = {self.decay_per_orbit!r}: must be > 0 '
                                 '(1/A^2 must grow for phi to decay)')
        if self.law == 'centre_manifold' and self.n_bar is not None \
                and self.decay_per_orbit is not None:
            raise ValueError('n_bar and decay_per_orbit are both set: give one of them')
        require_holds_nominal(self.system, self.limits)

    @property
    def poles(self) -> tuple[float, ...]:
        """The poles to place when k1..k4 are not given."""
        return self.closed_loop_poles if self.closed_loop_poles is not None else DEFAULT_POLES

    @property
    def target_decay(self) -> Optional[float]:
        """decay_per_orbit to solve n_bar for, or None when n_bar is given."""
        if self.n_bar is not None:
            return None
        return self.decay_per_orbit if self.decay_per_orbit is not None \
            else DEFAULT_DECAY_PER_ORBIT

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'ControllerConfig':
        ks = [values[f'k{i}'] for i in range(1, 5)]
        if any(k is not None for k in ks) and any(k is None for k in ks):
            missing = [f'k{i}' for i, k in enumerate(ks, start=1) if k is None]
            raise ValueError(f'k1..k4 must be given together: {", ".join(missing)} missing')
        poles = values['closed_loop_poles']
        return cls(system=system_from_values(values), limits=limits_from_values(values),
                   law=values['law'],
                   gains=None if ks[0] is None else tuple(ks),
                   closed_loop_poles=None if poles is None else tuple(poles),
                   m_bar=values['m_bar'], n_bar=values['n_bar'], p_bar=values['p_bar'],
                   decay_per_orbit=values['decay_per_orbit'])


def controller_values(path: str | Path) -> dict[str, Any]:
    return node_values(read_params_file(path), CONTROLLER_NODE,
                       SHARED_PARAMS + CONTROLLER_PARAMS)


def load_controller_config(path: str | Path) -> ControllerConfig:
    return ControllerConfig.from_values(controller_values(path))
