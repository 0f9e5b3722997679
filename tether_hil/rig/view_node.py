"""The view node ``tether_view``: the rig as a 3-D scene, for Foxglove (live or from a bag).

It subscribes to ``tether/state_true`` (raw: a 1 kHz plant costs it one copy of the bytes
per state) and, ``view_rate`` times per second of wall time, when a new state has come,
publishes the scene of the latest one (:mod:`tether_hil.present.scene`) on ``tether/markers``
(``visualization_msgs/MarkerArray``, frame ``orbital``, km) and its plot signals on
``tether/view_signals`` (:func:`tether_hil.present.view.view_signals`), both stamped with the
state's simulation time. The recorder records both; ``bag check`` does not check them
(they are a picture of the states it checks). The throttle is on wall time, never on
steps, so a lockstep run at 1,000 steps/s and a real-time run give a viewer the same rate.

With ``foxglove_port`` > 0 the node also runs a Foxglove WebSocket server
(:class:`tether_hil.present.view.LiveView`, on ``foxglove_host``, this machine by default) that
streams the markers, the view signals and, as they arrive, ``tether/state``,
``tether/state_true`` and ``tether/tension_command`` (the CDR bytes of each message, with
its ``ros2msg`` schema): open ``ws://HOST:PORT`` in Foxglove with the layout in
``docs/foxglove``.

Parameters: ``SHARED_PARAMS`` + ``VIEW_PARAMS`` (``tether_hil.present.view``), checked at start
(exit 2 with one line, as the other nodes). ``tether-hil run --view`` and the launch file's
``view:=true`` start it with ``use_sim_time``.
"""
from __future__ import annotations

from typing import Callable, Optional

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from tether_hil.present.live import LiveView
from tether_hil.present.scene import FRAME_ID, Scene
from tether_hil.present.view import VIEW_PARAMS, ViewConfig, view_signals
from tether_rig import messages
from tether_rig.names import VIEW_NODE
from tether_rig.params import SHARED_PARAMS
from tether_rig.runtime import declare_spec_parameters, guard_time_source, run_node

SPECS = SHARED_PARAMS + VIEW_PARAMS
FORWARDED = (messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC, messages.COMMAND_TOPIC)


class ViewNode(Node):
    def __init__(self) -> None:
        super().__init__(VIEW_NODE)
        guard_time_source(self)
        self.config = ViewConfig.from_values(declare_spec_parameters(self, SPECS))
        self.scene = Scene(self.config.scene)
        self._latest: Optional[bytes] = None  # the newest true state not yet shown
        self._markers_pub = self.create_publisher(MarkerArray, messages.MARKERS_TOPIC,
                                                  messages.view_qos())
        self._signals_pub = self.create_publisher(JointState, messages.VIEW_SIGNALS_TOPIC,
                                                  messages.view_qos())
        self.live: Optional[LiveView] = None
        if self.config.foxglove_port:
            self.live = self._start_live()
        state_true = self.resolve_topic_name(messages.STATE_TRUE_TOPIC)
        self._forward_true = self._forwarder(state_true) if self.live is not None else None
        for topic in FORWARDED if self.live is not None else (messages.STATE_TRUE_TOPIC,):
            name = self.resolve_topic_name(topic)
            self.create_subscription(
                messages.message_type(topic), name,
                self._on_state_true if name == state_true else self._forwarder(name),
                messages.view_qos(durable=topic.lstrip('/') not in messages.VOLATILE_TOPICS),
                raw=True)
        self.create_timer(self.config.period_s, self.publish_view,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'view at {self.config.view_rate:g} Hz of wall time on '
                               f'{self.resolve_topic_name(messages.MARKERS_TOPIC)}')

    def _start_live(self) -> LiveView:
        topics = FORWARDED + (messages.MARKERS_TOPIC, messages.VIEW_SIGNALS_TOPIC)
        live = LiveView(self.config.foxglove_host, self.config.foxglove_port, {
            self.resolve_topic_name(t): (messages.type_name(messages.message_type(t)),
                                         messages.message_definition(messages.message_type(t)))
            for t in topics})
        self.get_logger().info(f'Foxglove server on ws://{self.config.foxglove_host}:'
                               f'{live.port}')
        return live

    def _forwarder(self, topic: str) -> Callable[[bytes], None]:
        """A callback sending a message's bytes to the live server's ``topic`` channel."""
        def forward(data: bytes) -> None:
            self.live.log(topic, data, self.get_clock().now().nanoseconds)
        return forward

    def _on_state_true(self, data: bytes) -> None:
        self._latest = data
        if self._forward_true is not None:
            self._forward_true(data)

    def publish_view(self) -> None:
        """The scene and the signals of the newest true state, if one came since the last."""
        data, self._latest = self._latest, None
        if data is None:
            return
        try:
            stamp, state, applied = messages.msg_to_state(
                messages.deserialize(data, messages.STATE_TRUE_TOPIC))
        except ValueError as err:  # a malformed or non-finite state: nothing to draw
            self.get_logger().warning(f'state not shown: {err}', throttle_duration_sec=2.0)
            return
        markers = messages.markers_to_msg(self.scene.update(state), stamp, FRAME_ID)
        signals = messages.view_signals_msg(
            view_signals(state, applied, self.config.system, self.config.limits), stamp)
        self._markers_pub.publish(markers)
        self._signals_pub.publish(signals)
        if self.live is not None:
            now = self.get_clock().now().nanoseconds
            for topic, msg in ((messages.MARKERS_TOPIC, markers),
                               (messages.VIEW_SIGNALS_TOPIC, signals)):
                self.live.log(self.resolve_topic_name(topic), messages.serialize(msg), now)

    def close(self) -> None:
        if self.live is not None:
            self.live.close()


def main(args: Optional[list[str]] = None) -> None:
    run_node(ViewNode, VIEW_NODE, args, finalise=ViewNode.close)


if __name__ == '__main__':
    main()
