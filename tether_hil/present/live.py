"""The live Foxglove view: a WebSocket server (``foxglove-sdk``) with one channel per
forwarded topic, each carrying the CDR bytes of the ROS message with its ``ros2msg``
schema, as Foxglove reads a ROS 2 bag; a client subscribes per the Foxglove WebSocket
protocol (``foxglove.websocket.v1``).
"""
from __future__ import annotations

from typing import Mapping, Optional

from tether_rig.errors import ConfigError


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
