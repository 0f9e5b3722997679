"""The recorder node as a subprocess: clean stops finalise the bag, SIGKILL loses < 1 s.

The recorder runs as ``python -m tether_hil.rig.recorder`` (the console script exists only once
the package is installed). Messages come from the test process's driver node; stand-ins
named tether_plant and tether_controller, spun by the same executor, answer the
recorder's parameter requests.
"""
from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tether_hil import bag
from tether_hil.bag.platform import platform_record
from tether_hil.rig.recorder import law_summary
from tether_hil.rig.supervisor import Supervisor
from tether_rig import messages
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE
from tether_controller.params import CONTROLLER_PARAMS
from tether_rig.params import SHARED_PARAMS
from tether_sim.params import PLANT_PARAMS
from tether_rig.runtime import declare_spec_parameters

START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 20.0
RATE_HZ = 50.0  # publish rate of the crash test
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STATE = '/' + messages.STATE_TOPIC
COMMAND = '/' + messages.COMMAND_TOPIC


@pytest.fixture
def recorder(tmp_path: Path) -> Iterator:
    """``recorder(*ros_args)`` starts a recorder under a Supervisor (stopped at teardown)."""
    with Supervisor(tmp_path / 'logs', grace_s=STOP_TIMEOUT_S) as supervisor:
        def start(*ros_args: str) -> tuple[subprocess.Popen, Path]:
            child = supervisor.start('recorder', [
                sys.executable, '-m', 'tether_hil.rig.recorder', '--ros-args', *ros_args],
                node=True)
            return child.popen, child.log
        yield start


def wait_exit(popen: subprocess.Popen, log: Path) -> int:
    try:
        return popen.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f'recorder still running after {STOP_TIMEOUT_S} s:\n{log.read_text()}')


def stand_in(driver, name: str, specs, overrides: dict) -> Node:
    """A node named like a rig node that declares its parameters, spun by the driver."""
    node = Node(name, context=driver.node.context,
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    declare_spec_parameters(node, specs)
    driver.executor.add_node(node)
    return node


def publishers(driver):
    clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    pubs = {STATE: driver.publisher(messages.STATE_TOPIC),
            COMMAND: driver.publisher(messages.COMMAND_TOPIC),
            messages.DIAGNOSTICS_TOPIC: driver.node.create_publisher(
                DiagnosticArray, messages.DIAGNOSTICS_TOPIC, 10),
            messages.CLOCK_TOPIC: driver.node.create_publisher(
                Clock, messages.CLOCK_TOPIC, clock_qos)}
    for pub in pubs.values():
        driver.wait_matched(pub, START_TIMEOUT_S)
    return pubs


def state(k: int):
    return messages.state_to_msg([0.001 * k, 0.0, 0.0, 0.0, 20_000.0 + k, 0.0],
                                 k * 5 * messages.NS_PER_S, -40.0 - 0.01 * k)


def test_sigint_finalises_a_bag_rosbags_reads(driver, recorder, tmp_path):
    stand_in(driver, PLANT_NODE, SHARED_PARAMS + PLANT_PARAMS, {'mode': 'lockstep'})
    stand_in(driver, CONTROLLER_NODE, SHARED_PARAMS + CONTROLLER_PARAMS,
             {'decay_per_orbit': 25.0})
    path = tmp_path / 'run'
    popen, log = recorder('-p', f'bag_path:={path}')
    pubs = publishers(driver)
    n = 40
    for k in range(n):
        pubs[STATE].publish(state(k))
        pubs[COMMAND].publish(messages.command_to_msg(-41.0 - k, k * 5 * messages.NS_PER_S))
        pubs[messages.CLOCK_TOPIC].publish(messages.clock_msg(k * 5 * messages.NS_PER_S))
        if k % 10 == 0:
            pubs[messages.DIAGNOSTICS_TOPIC].publish(messages.diagnostics_msg(
                k, 'tether_plant', 'OK', 'running', {'step': k}))
        driver.spin_for(0.01)
    driver.spin_until(lambda: 'recorded the parameters and the law' in log.read_text(),
                      START_TIMEOUT_S, 'the recorder to fetch the parameters')
    driver.spin_for(0.5)  # let the last messages arrive
    popen.send_signal(signal.SIGINT)
    assert wait_exit(popen, log) == 0, log.read_text()

    with Reader(path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts[STATE] == n and counts[COMMAND] == n
        assert counts[messages.DIAGNOSTICS_TOPIC] == 4
        assert counts[messages.CLOCK_TOPIC] >= 1  # best effort: may drop
        conns = [c for c in reader.connections if c.topic == STATE]
        assert conns[0].digest == TYPESTORE.hash_rihs01('sensor_msgs/msg/JointState')
        got = [TYPESTORE.deserialize_cdr(raw, conn.msgtype)
               for conn, _, raw in reader.messages(connections=conns)]
    assert [m.header.stamp.sec for m in got] == [k * 5 for k in range(n)]
    assert [m.position[2] for m in got] == [20_000.0 + k for k in range(n)]
    assert got[7].effort[2] == pytest.approx(-40.07)

    recorded = bag.read_bag(path)
    log_times = [m.log_time_ns for m in recorded.messages]
    assert log_times == sorted(log_times) and log_times[0] > 0  # wall clock receive times
    assert all(m.publish_time_ns > 0 for m in recorded.messages)
    assert 'reliability: reliable' in recorded.topics[STATE].qos_yaml
    assert 'reliability: best_effort' in recorded.topics[messages.CLOCK_TOPIC].qos_yaml
    params = recorded.parameters
    assert set(params) == {PLANT_NODE, CONTROLLER_NODE, 'tether_recorder'}
    assert params[CONTROLLER_NODE]['decay_per_orbit'] == 25.0
    assert params['tether_recorder']['bag_path'] == str(path)
    assert recorded.law == law_summary(params[CONTROLLER_NODE])
    assert recorded.law['predicted_decay_per_orbit'] == pytest.approx(25.0)
    assert recorded.platform == platform_record()  # the recorder's machine


def test_every_command_publisher_is_recorded_once_whatever_its_qos(driver, recorder,
                                                                   tmp_path):
    """The rig's transient-local publisher (heard by both of the recorder's command
    subscriptions, written once), a volatile one and a best-effort one (a rogue's QoS)."""
    path = tmp_path / 'any_qos'
    popen, log = recorder('-p', f'bag_path:={path}')
    n = 20
    # a reliable publisher keeps its messages for a slow reader only within its history: 2n
    qos = {'rig': messages.rig_qos(), 'volatile': 2 * n,
           'best_effort': QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)}
    pubs = {name: driver.node.create_publisher(JointState, messages.COMMAND_TOPIC, q)
            for name, q in qos.items()}
    # the recorder's readers each writer matches: all three, the two volatile ones (reliable
    # and best effort), the best-effort one
    for name, count in (('rig', 3), ('volatile', 2), ('best_effort', 1)):
        driver.wait_matched(pubs[name], START_TIMEOUT_S, count)
    for k in range(n):
        for offset, pub in enumerate(pubs.values()):
            pub.publish(messages.command_to_msg(-(100.0 * offset + k), k))
        driver.spin_for(0.01)
    for name in ('rig', 'volatile'):  # reliable: every matched reader has acknowledged them
        assert pubs[name].wait_for_all_acked(Duration(seconds=START_TIMEOUT_S)), name
    driver.spin_for(0.5)
    popen.send_signal(signal.SIGINT)
    assert wait_exit(popen, log) == 0, log.read_text()
    tensions = [messages.msg_to_command(messages.deserialize(m.data, m.topic))[1]
                for m in bag.read_bag(path).messages if m.topic == COMMAND]
    assert len(tensions) == len(set(tensions))  # none written twice
    for offset, name in enumerate(qos):
        got = {t for t in tensions if -100.0 * offset - n < t <= -100.0 * offset}
        if name == 'best_effort':
            assert got, 'no best-effort command recorded'  # best effort may drop some
        else:
            assert len(got) == n, name


def test_sigterm_finalises_without_the_rig_nodes(driver, recorder, tmp_path):
    path = tmp_path / 'alone'
    popen, log = recorder('-p', f'bag_path:={path}')
    pub = driver.publisher(messages.STATE_TOPIC)
    driver.wait_matched(pub, START_TIMEOUT_S)
    for k in range(10):
        pub.publish(state(k))
        driver.spin_for(0.01)
    driver.spin_for(0.5)
    popen.send_signal(signal.SIGTERM)
    assert wait_exit(popen, log) == 0, log.read_text()
    recorded = bag.read_bag(path)
    assert {t: v.message_count for t, v in recorded.topics.items()} == {STATE: 10}
    assert set(recorded.parameters) == {'tether_recorder'}
    assert recorded.law is None
    assert recorded.platform == platform_record()  # whatever the nodes answered
    assert 'no parameters from tether_plant, tether_controller' in log.read_text()


def test_clean_stop_logs_no_rosout_failure(driver, recorder, tmp_path):
    """The closing line is logged, and not through a rosout the signal has shut down."""
    path = tmp_path / 'quiet'
    popen, log = recorder('-p', f'bag_path:={path}')
    driver.spin_until(lambda: 'recording into' in log.read_text(), START_TIMEOUT_S,
                      'the recorder to start')
    popen.send_signal(signal.SIGINT)
    assert wait_exit(popen, log) == 0, log.read_text()
    text = log.read_text()
    assert f'bag {path} closed: no topics' in text
    assert 'Failed to publish log message to rosout' not in text, text


def test_sigkill_loses_under_a_second_and_recover_repairs(driver, recorder, tmp_path):
    path = tmp_path / 'killed'
    popen, log = recorder('-p', f'bag_path:={path}')
    pub = driver.publisher(messages.STATE_TOPIC)
    driver.wait_matched(pub, START_TIMEOUT_S)
    published = 0
    start = time.monotonic()
    while time.monotonic() - start < 3.0:  # publish at RATE_HZ, kill while still publishing
        pub.publish(state(published))
        published += 1
        driver.spin_for(max(0.0, start + published / RATE_HZ - time.monotonic()))
    popen.kill()
    popen.wait(timeout=STOP_TIMEOUT_S)

    with pytest.raises(ValueError, match='truncated: run tether-hil bag recover'):
        bag.read_bag(path)
    report = bag.recover(path)
    recovered = bag.read_bag(path)
    stamps = [TYPESTORE.deserialize_cdr(m.data, 'sensor_msgs/msg/JointState').header.stamp.sec
              for m in recovered.on(STATE)]
    assert stamps == [k * 5 for k in range(len(stamps))]  # a gap-free prefix
    lost = published - len(stamps)
    print(f'\nSIGKILL at {RATE_HZ:g} Hz: published {published}, recovered {len(stamps)}, '
          f'lost {lost} ({lost / RATE_HZ:.2f} s), dropped {report.bytes_dropped} bytes')
    assert report.messages_per_topic == {STATE: len(stamps)}
    assert 0 <= lost <= math.ceil(RATE_HZ * 1.0)
    with Reader(path) as reader:  # and the bound copies of the records on the writer's own
        assert sum(c.msgcount for c in reader.connections
                   if c.topic != bag.RUN_RECORD_TOPIC) == len(stamps)


@pytest.mark.parametrize('args, message', [
    (('-p', 'bogus:=1'), 'unknown parameter(s) bogus'),
    ((), 'bag_path'),
    (('-p', 'overwrite:=1'), 'overwrite = 1'),
])
def test_bad_parameters_exit_2(recorder, tmp_path, args, message):
    bag_args = () if args == () else ('-p', f'bag_path:={tmp_path / "b"}')
    popen, log = recorder(*bag_args, *args)
    assert wait_exit(popen, log) == 2
    assert message in log.read_text()
    assert not (tmp_path / 'b').exists()


def test_existing_bag_is_refused_then_kept_by_an_overwrite_without_a_state(recorder, tmp_path):
    path = tmp_path / 'old'
    path.mkdir()
    (path / 'metadata.yaml').write_text('x: 1\n')
    popen, log = recorder('-p', f'bag_path:={path}')
    assert wait_exit(popen, log) == 2
    assert 'not empty' in log.read_text()
    popen, log = recorder('-p', f'bag_path:={path}', '-p', 'overwrite:=true')
    deadline = time.monotonic() + START_TIMEOUT_S
    while 'recording into' not in log.read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert (path / 'metadata.yaml').read_text() == 'x: 1\n'  # until the new one is final
    popen.send_signal(signal.SIGINT)
    assert wait_exit(popen, log) == 0, log.read_text()
    # no state recorded: the old one is not traded for an empty bag
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml']
    assert (path / 'metadata.yaml').read_text() == 'x: 1\n'
    assert 'kept the old bag' in log.read_text()
