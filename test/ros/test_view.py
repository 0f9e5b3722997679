"""The view node over DDS: markers of the latest true state at its rate bound, its live
Foxglove server answering a real WebSocket client, and a run with ``--view`` that records
the markers and still passes ``bag check``."""
import asyncio
import json
import math
import socket
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import websockets
from rclpy.qos import QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from tether_hil.analysis.replay.record import load_run
from tether_hil.bag import read_bag
from tether_hil.present.scene import FRAME_ID, M_PER_KM, subsatellite_position
from tether_rig import messages

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
VIEW_RATE = 5.0  # [Hz]
STATE_RATE = 200.0  # [Hz] the test's stand-in plant, 40 states per view
PUBLISH_S = 3.0
START_TIMEOUT_S = 30.0
RUN_TIMEOUT_S = 240.0


def subsatellite(shapes) -> np.ndarray:
    return {(s.ns, s.id): s for s in shapes}[('subsatellite', 0)].points[0]


def test_view_node_publishes_the_latest_state_at_its_rate_bound(
        driver, start_node, params_file):
    start_node('view', params_file(), '-p', f'view_rate:={VIEW_RATE}')
    received = []  # (wall time, stamp, shapes)
    driver.node.create_subscription(
        MarkerArray, messages.MARKERS_TOPIC,
        lambda m: received.append((time.monotonic(), *messages.msg_to_shapes(m))),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    pub = driver.publisher(messages.STATE_TRUE_TOPIC)
    driver.wait_matched(pub)
    sent = {}  # stamp -> state
    first = time.monotonic()
    k = 0
    while time.monotonic() - first < PUBLISH_S or not received:
        assert time.monotonic() - first < START_TIMEOUT_S, 'no markers from the view node'
        stamp = (k + 1) * 5 * messages.NS_PER_S
        state = (0.1 * math.sin(0.01 * k), 0.0, 0.2 * math.cos(0.01 * k), 0.0,
                 20_000.0 + k, 0.0)
        pub.publish(messages.state_to_msg(state, stamp, -40.0, -40.0))
        sent[stamp] = state
        k += 1
        driver.spin_for(1.0 / STATE_RATE)
    driver.spin_for(2.0 / VIEW_RATE)  # the last view on its way
    last = received[-1][0]
    # a steady timer of period 1/rate started before the first state: at most one view per
    # period from the first state on (the +1: a view in the period the first state came in)
    assert len(received) <= math.floor((last - first) * VIEW_RATE) + 1, \
        (len(received), last - first)
    assert len(received) < len(sent) / 10  # throttled, never every state
    for _, stamp, frame, shapes in received:
        assert frame == FRAME_ID
        assert stamp in sent  # a state that was published, drawn where it is
        np.testing.assert_allclose(subsatellite(shapes) * M_PER_KM,
                                   subsatellite_position(sent[stamp]), rtol=1e-12)
    stamps = [r[1] for r in received]
    assert stamps == sorted(set(stamps))  # each view newer than the one before


@pytest.mark.parametrize('argument, name', [
    ('view_rate:=0.0', 'view_rate'), ('foxglove_port:=70000', 'foxglove_port'),
    ('trail_pts:=3', 'trail_pts')])
def test_bad_view_parameters_exit_2_with_one_line(start_node, params_file, argument, name):
    view = start_node('view', params_file(), '-p', argument)
    assert view.wait(START_TIMEOUT_S) == 2, view.output()
    lines = [line for line in view.output().splitlines() if line.strip()]
    assert len(lines) == 1 and '[ERROR]' in lines[0] and name in lines[0], lines


def free_port() -> int:
    """A port the system gives (bind 0), free when this returns."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


async def first_marker_frame(port: int, driver, publish, timeout: float) -> bytes:
    """Connect (retrying while the node starts), subscribe to /tether/markers per the
    Foxglove WebSocket protocol and return the first message frame, publishing states."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            ws = await websockets.connect(f'ws://127.0.0.1:{port}',
                                          subprotocols=['foxglove.sdk.v1'], open_timeout=5)
            break
        except OSError:
            assert time.monotonic() < deadline, f'no Foxglove server on port {port}'
            driver.spin_for(0.2)
    async with ws:
        channels = {}
        while '/' + messages.MARKERS_TOPIC not in channels:
            assert time.monotonic() < deadline, f'no advertisement: {channels}'
            msg = json.loads(await asyncio.wait_for(ws.recv(), timeout))
            if msg['op'] == 'advertise':
                channels.update({c['topic']: c['id'] for c in msg['channels']})
        assert {'/' + t for t in (messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC,
                                  messages.COMMAND_TOPIC, messages.VIEW_SIGNALS_TOPIC)} \
            <= set(channels)
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': 1, 'channelId': channels['/' + messages.MARKERS_TOPIC]}]}))
        while True:
            assert time.monotonic() < deadline, 'no marker frame from the Foxglove server'
            publish()
            driver.spin_for(0.02)
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.05)
            except TimeoutError:
                continue
            if isinstance(frame, bytes):
                return frame


def test_view_node_serves_the_markers_to_a_foxglove_client(driver, start_node, params_file):
    port = free_port()
    start_node('view', params_file(), '-p', f'foxglove_port:={port}', '-p', 'view_rate:=20.0')
    pub = driver.publisher(messages.STATE_TRUE_TOPIC)
    driver.wait_matched(pub)
    state = (0.1, 0.0, 0.2, 0.0, 20_000.0, 0.0)
    count = [0]

    def publish() -> None:
        count[0] += 1
        pub.publish(messages.state_to_msg(state, count[0] * messages.NS_PER_S, -40.0, -40.0))
    frame = asyncio.run(first_marker_frame(port, driver, publish, START_TIMEOUT_S))
    opcode, subscription = struct.unpack_from('<BI', frame)
    assert (opcode, subscription) == (1, 1)
    stamp, frame_id, shapes = messages.msg_to_shapes(messages.deserialize(
        frame[struct.calcsize('<BIQ'):], messages.MARKERS_TOPIC))
    assert frame_id == FRAME_ID and 1 <= stamp // messages.NS_PER_S <= count[0]
    np.testing.assert_allclose(subsatellite(shapes) * M_PER_KM, subsatellite_position(state),
                               rtol=1e-12)


def test_run_with_view_records_markers_and_passes_bag_check(tmp_path, run_program):
    bag_dir = tmp_path / 'run'
    done = run_program([sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file',
                        str(CONFIG), '--orbits', '2', '--bag', str(bag_dir), '--no-plot',
                        '--view', '--json'], RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout)
    assert all(line.startswith(('PASS', 'SKIP')) for line in result['checks']), \
        result['checks']
    check = run_program([sys.executable, '-m', 'tether_hil.cli', 'bag', 'check',
                         str(bag_dir)], RUN_TIMEOUT_S)
    assert check.returncode == 0, check.stdout + check.stderr
    recorded = read_bag(bag_dir)
    markers = recorded.on('/' + messages.MARKERS_TOPIC)
    signals = recorded.on('/' + messages.VIEW_SIGNALS_TOPIC)
    assert markers and len(signals) == len(markers)
    run = load_run(bag_dir)
    assert len(markers) < len(run.state_stamps_ns) / 10  # the view rate, not every step
    assert run.true_states is not None
    true_states = dict(zip(run.state_stamps_ns.tolist(), run.true_states))
    for m in markers:  # each view is the scene of a recorded true state
        stamp, frame, shapes = messages.msg_to_shapes(
            messages.deserialize(m.data, messages.MARKERS_TOPIC))
        assert frame == FRAME_ID
        np.testing.assert_allclose(subsatellite(shapes) * M_PER_KM,
                                   subsatellite_position(true_states[stamp]), rtol=1e-12)
