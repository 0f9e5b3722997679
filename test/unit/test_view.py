"""The view without ROS: its settings, its plot signals, the MarkerArray round trip and the
live Foxglove server, tested with a real WebSocket client (``websockets``)."""
import asyncio
import json
import math
import struct

import numpy as np
import pytest
import websockets

from tether_hil.present.live import LiveView
from tether_hil.present.scene import FRAME_ID, Scene, SceneConfig
from tether_hil.present.view import VIEW_PARAMS, ViewConfig, view_signals
from tether_rig import messages
from tether_rig.errors import ConfigError
from tether_rig.params import SHARED_PARAMS, resolve
from tether_sim.model import TetherSystem
from tether_sim.params import TensionLimits

SUBPROTOCOL = 'foxglove.sdk.v1'  # what foxglove-sdk 0.30 serves (the app asks for it)
MESSAGE_DATA = 0x01  # binary opcode of a message on a subscription


def values(**changes):
    return resolve(SHARED_PARAMS + VIEW_PARAMS, changes, 'test')


def test_message_round_trip_of_the_scene():
    view = Scene(SceneConfig(nominal_length=20_000.0, trail_points=4))
    for k in range(4):
        scene = view.update((0.1, 0.0, 0.05 * k, 0.0, 20_000.0 + k, 0.0))
    msg = messages.markers_to_msg(scene, 123_456_789_012, FRAME_ID)
    again = messages.deserialize(messages.serialize(msg), messages.MARKERS_TOPIC)
    stamp, frame, shapes = messages.msg_to_shapes(again)
    assert (stamp, frame) == (123_456_789_012, FRAME_ID)
    assert shapes == scene
    kinds = {m.ns: m.type for m in again.markers}
    assert kinds['subsatellite'] == again.markers[0].SPHERE
    assert kinds['tether'] == again.markers[0].LINE_STRIP


def test_foreign_markers_are_refused():
    scene = Scene(SceneConfig(nominal_length=1000.0)).update((0, 0, 0, 0, 1000.0, 0))
    msg = messages.markers_to_msg(scene, 5, FRAME_ID)
    msg.markers[0].type = msg.markers[0].CUBE
    with pytest.raises(ValueError, match='not a marker of the rig'):
        messages.msg_to_shapes(msg)
    msg = messages.markers_to_msg(scene, 5, FRAME_ID)
    msg.markers[1].header.frame_id = 'map'
    with pytest.raises(ValueError, match='2 different stamps or frames'):
        messages.msg_to_shapes(msg)


def test_view_signals_against_the_equilibrium_and_the_band():
    system = TetherSystem(6_678_137.0, 3.986004418e14, 500.0, 20_000.0, 'inward')
    limits = TensionLimits(5.0, 100.0)
    signals = view_signals((0.1, 0.0, math.pi + 0.02, 0.0, 20_150.0, 0.0), -42.0, system,
                           limits)
    assert signals == pytest.approx((0.1, 0.02, 150.0, 42.0, 5.0, 100.0), abs=1e-12)
    msg = messages.deserialize(messages.serialize(messages.view_signals_msg(signals, 77)),
                               messages.VIEW_SIGNALS_TOPIC)
    assert messages.msg_to_view_signals(msg) == (77, signals)
    assert list(msg.name) == list(messages.VIEW_SIGNALS)


@pytest.mark.parametrize('changes, words', [
    ({'view_rate': 0.0}, 'view_rate = 0.0'),
    ({'view_rate': 1000.0}, 'view_rate = 1000.0'),
    ({'foxglove_port': 70000}, 'foxglove_port = 70000'),
    ({'foxglove_port': -1}, 'foxglove_port = -1'),
    ({'foxglove_host': ' '}, "foxglove_host = ' '"),
    ({'trail_points': -3}, 'trail_points = -3'),
])
def test_bad_view_parameters_are_refused_by_name(changes, words):
    with pytest.raises(ConfigError, match=words):
        ViewConfig.from_values(values(**changes))


def test_default_view_config():
    config = ViewConfig.from_values(values())
    assert config.period_s == pytest.approx(0.1)
    assert config.foxglove_port == 0 and config.foxglove_host == '127.0.0.1'
    assert config.scene.nominal_length == 20_000.0


async def receive_one_message(port: int, live: LiveView, topic: str, data: bytes):
    """Connect, wait for the channel's advertisement, subscribe, and read the first message
    (logging ``data`` until one arrives, at most 10 s)."""
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                  open_timeout=10) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels, info = {}, None
        async with asyncio.timeout(10):
            while topic not in channels:
                msg = json.loads(await ws.recv())
                if msg['op'] == 'serverInfo':
                    info = msg
                elif msg['op'] == 'advertise':
                    channels.update({c['topic']: c for c in msg['channels']})
        assert info is not None and info['name'] == 'tether_hil'
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': 42, 'channelId': channels[topic]['id']}]}))
        async with asyncio.timeout(10):
            while True:
                live.log(topic, data, 1_000)
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.05)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes):
                    return channels[topic], frame


def test_live_view_serves_the_markers_to_a_websocket_client():
    msg = messages.markers_to_msg(
        Scene(SceneConfig(nominal_length=20_000.0)).update((0.1, 0, 0.2, 0, 20_000.0, 0)),
        9_000_000_000, FRAME_ID)
    data = messages.serialize(msg)
    topic = '/' + messages.MARKERS_TOPIC
    definition = messages.message_definition(messages.message_type(topic))
    live = LiveView('127.0.0.1', 0, {topic: ('visualization_msgs/msg/MarkerArray', definition)})
    try:
        assert live.port > 0
        channel, frame = asyncio.run(receive_one_message(live.port, live, topic, data))
    finally:
        live.close()
    assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == \
        ('cdr', 'visualization_msgs/msg/MarkerArray', 'ros2msg')
    assert channel['schema'] == definition
    opcode, subscription, log_time = struct.unpack_from('<BIQ', frame)
    assert (opcode, subscription, log_time) == (MESSAGE_DATA, 42, 1_000)
    payload = frame[struct.calcsize('<BIQ'):]
    assert payload == data
    _, _, shapes = messages.msg_to_shapes(messages.deserialize(payload, topic))
    sub = {(s.ns, s.id): s for s in shapes}[('subsatellite', 0)]
    assert np.linalg.norm(sub.points[0]) == pytest.approx(20.0)


def test_a_busy_port_is_refused_with_one_line():
    live = LiveView('127.0.0.1', 0, {})
    try:
        with pytest.raises(ConfigError, match=f'127.0.0.1:{live.port}: cannot start'):
            LiveView('127.0.0.1', live.port, {})
    finally:
        live.close()
