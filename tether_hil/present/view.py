"""The rig's view without ROS: the view node's settings (:class:`ViewConfig`) and its plot
signals (:func:`view_signals`: phi, theta - theta_eq, l - l*, -T and the band), what the
Foxglove layout plots. The node is :mod:`tether_hil.rig.view_node`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from tether_hil.present.scene import SceneConfig
from tether_rig.errors import ConfigError, quote
from tether_rig.names import LENGTH, PHI, THETA
from tether_rig.params import ParamSpec
from tether_sim.model import TetherSystem
from tether_sim.params import TensionLimits, limits_from_values, system_from_values

MAX_VIEW_RATE = 100.0  # [Hz] of wall time: beyond it a viewer gains nothing and a bag grows
MAX_PORT = 65535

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


@dataclass(frozen=True)
class ViewConfig:
    """The view node's settings.

    Parameters
    ----------
    system, limits : the shared physics (l*, equilibrium) and tension band
    scene : what the scene draws (:class:`tether_hil.present.scene.SceneConfig`)
    view_rate : markers per second of wall time [Hz], in (0, ``MAX_VIEW_RATE``]
    foxglove_port : the live server's port, 0: no server
    foxglove_host : the address it listens on
    """

    system: TetherSystem
    limits: TensionLimits
    scene: SceneConfig
    view_rate: float = 10.0
    foxglove_port: int = 0
    foxglove_host: str = '127.0.0.1'

    def __post_init__(self) -> None:
        rate = self.view_rate
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) \
                or not math.isfinite(rate) or not 0.0 < rate <= MAX_VIEW_RATE:
            raise ConfigError(f'view_rate = {quote(rate)}: must be a number in '
                              f'(0, {MAX_VIEW_RATE:g}] [Hz of wall time]')
        port = self.foxglove_port
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= MAX_PORT:
            raise ConfigError(f'foxglove_port = {quote(port)}: must be an integer in '
                              f'[0, {MAX_PORT}] (0: no server)')
        if not isinstance(self.foxglove_host, str) or not self.foxglove_host.strip():
            raise ConfigError(f'foxglove_host = {quote(self.foxglove_host)}: must be an '
                              'address, e.g. 127.0.0.1')

    @property
    def period_s(self) -> float:
        """Wall time between two views [s]."""
        return 1.0 / self.view_rate

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'ViewConfig':
        return cls(system=system_from_values(values), limits=limits_from_values(values),
                   scene=SceneConfig(nominal_length=values['nominal_length'],
                                     trail_points=values['trail_points'],
                                     axes=values['show_axes']),
                   view_rate=values['view_rate'], foxglove_port=values['foxglove_port'],
                   foxglove_host=values['foxglove_host'])


def view_signals(state: Sequence[float], applied_tension: float, system: TetherSystem,
                 limits: TensionLimits) -> tuple[float, ...]:
    """``tether_rig.messages.VIEW_SIGNALS`` of a true state.

    Parameters
    ----------
    state : the true state in ``STATE_NAMES`` order [rad, rad/s, rad, rad/s, m, m/s]
    applied_tension : T applied over the last step [N], negative pulls

    Returns
    -------
    phi [rad], theta - theta_eq [rad], l - l* [m], -T [N], tension_min [N], tension_max [N]
    """
    equilibrium = system.equilibrium_state()
    return (float(state[PHI]), float(state[THETA] - equilibrium[THETA]),
            float(state[LENGTH] - system.nominal_length), -float(applied_tension),
            float(limits.tension_min), float(limits.tension_max))
