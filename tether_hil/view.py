"""The rig's view, without ROS: its settings, its plot signals and a live Foxglove server.

* :class:`ViewConfig`: the ``tether_view`` node's parameters (``tether_hil.node_params.VIEW_PARAMS``
  plus the shared physics), validated;
* :func:`view_signals`: the values of ``tether/view_signals`` for a true state (phi,
  theta - theta_eq, l - l*, -T and the band), what the Foxglove layout plots;
* :class:`LiveView`: a Foxglove WebSocket server (``foxglove-sdk``) with one channel per
  forwarded topic, each carrying the CDR bytes of the ROS message with its ``ros2msg``
  schema, as Foxglove reads a ROS 2 bag; a client subscribes per the Foxglove WebSocket
  protocol (``foxglove.websocket.v1``).

The node (:mod:`tether_hil.view_node`) wires these to topics and timers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

from tether_hil.scene import SceneConfig
from tether_rig.errors import ConfigError, quote
from tether_rig.names import LENGTH, PHI, THETA
from tether_sim.model import TetherSystem
from tether_sim.params import TensionLimits, limits_from_values, system_from_values

MAX_VIEW_RATE = 100.0  # [Hz] of wall time: beyond it a viewer gains nothing and a bag grows
MAX_PORT = 65535


@dataclass(frozen=True)
class ViewConfig:
    """The view node's settings.

    Parameters
    ----------
    system, limits : the shared physics (l*, equilibrium) and tension band
    scene : what the scene draws (:class:`tether_hil.scene.SceneConfig`)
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


class LiveView:
    """A Foxglove WebSocket server on ``host:port`` (0: a free port, see ``port``).

    ``channels``: {topic: (ROS type name 'pkg/msg/Name', ros2msg schema text)}; each is
    advertised to every client, which may subscribe to it. The server has its own
    ``foxglove.Context``, so nothing else this process logs reaches it.
    """

    def __init__(self, host: str, port: int, channels: Mapping[str, tuple[str, str]],
                 name: str = 'tether_hil') -> None:
        import foxglove

        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port,
                                                 context=self._context)
        except RuntimeError as err:  # FoxgloveError: a busy port, an unknown host
            raise ConfigError(f'foxglove_host:foxglove_port = {host}:{port}: cannot start '
                              f'the Foxglove server ({err})') from None
        self._channels = {
            topic: foxglove.Channel(topic, message_encoding='cdr', context=self._context,
                                    schema=foxglove.Schema(name=type_name, encoding='ros2msg',
                                                           data=definition.encode()))
            for topic, (type_name, definition) in channels.items()}

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    def log(self, topic: str, data: bytes, log_time_ns: Optional[int] = None) -> None:
        """Send the CDR bytes of one message of ``topic`` to its subscribers (if any)."""
        channel = self._channels[topic]
        if channel.has_sinks():
            channel.log(data, log_time=log_time_ns)

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()


__all__ = ['ViewConfig', 'LiveView', 'view_signals', 'MAX_VIEW_RATE']
