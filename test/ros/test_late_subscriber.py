"""A subscriber that joins a running rig late (``ros2 topic echo --once tether/state``)
gets the present: the plant publishes ``tether/state`` volatile (issue 23), so there is no
history to replay; the recorder still gets every state (its subscription is one the plant
waits for: ``test_hil_run.py`` checks every step of a run bit for bit).

``ros2 topic echo`` asks for transient-local only when every publisher offers it, and for
reliable when every publisher is: against the plant it asks reliable, volatile, depth 10.
"""
from __future__ import annotations

import time

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from tether_rig import messages


def echo_qos(infos: list, depth: int = 10) -> QoSProfile:
    """The QoS ``ros2 topic echo`` (Jazzy, ``EchoVerb.choose_qos``) asks for, given the
    publishers' ``infos``: reliable and transient-local where every publisher offers it."""
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    durable = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                      else DurabilityPolicy.VOLATILE)


LATE_QOS = {  # what a late subscriber asks for, given the publishers
    'as ros2 topic echo chooses': echo_qos,
    'sensor data, depth 5': lambda infos: QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE),
}
TIME_SCALE = 2.0  # realtime: a state every 2.5 s of wall time
LATE_JOIN_S = 1.2  # after a state: the latest state is older than 1 s by then
STATE_WAIT_S = 30.0  # the plant's start, and its next state, on a loaded machine


@pytest.mark.parametrize('qos', LATE_QOS)
def test_a_late_subscriber_gets_a_state_less_than_1_s_old(driver, start_node, params_file,
                                                          qos):
    path = params_file(shared={'mode': 'realtime', 'time_scale': TIME_SCALE})
    seen: dict[int, float] = {}  # stamp -> when the early subscriber got it (monotonic)
    driver.subscribe(messages.STATE_TOPIC, lambda m: seen.setdefault(
        messages.stamp_to_ns(m.header.stamp), time.monotonic()))
    start_node('plant', path)
    driver.spin_until(lambda: len(seen) >= 3, STATE_WAIT_S + 3 * 5.0 / TIME_SCALE,
                      'three states')  # a history would hold a few by now
    latest = max(seen)
    driver.spin_until(lambda: time.monotonic() - seen[latest] > LATE_JOIN_S
                      and max(seen) == latest, STATE_WAIT_S, f'{LATE_JOIN_S:g} s after a state')
    first: list[tuple[int, float]] = []
    infos = driver.node.get_publishers_info_by_topic('/' + messages.STATE_TOPIC)
    driver.node.create_subscription(JointState, messages.STATE_TOPIC, lambda m: first.append(
        (messages.stamp_to_ns(m.header.stamp), time.monotonic())), LATE_QOS[qos](infos))
    driver.spin_until(lambda: first and first[0][0] in seen, STATE_WAIT_S,
                      'the late subscriber\'s first state')
    stamp, received = first[0]
    age = received - seen[stamp]
    assert stamp > latest, f'the first state ({stamp} ns) is from before the subscriber joined'
    assert age < 1.0, f'the first state ({stamp} ns) was {age:.2f} s old ({len(first)} got)'


def test_the_plant_offers_state_and_clock_volatile_the_true_state_with_history(
        driver, start_node, params_file):
    start_node('plant', params_file(shared={'mode': 'realtime', 'time_scale': TIME_SCALE}))
    offered = {}
    for topic in (messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC, messages.CLOCK_TOPIC):
        name = '/' + topic.lstrip('/')
        infos = driver.spin_until(lambda: driver.node.get_publishers_info_by_topic(name),
                                  STATE_WAIT_S, f'the plant\'s publisher on {name}')
        offered[topic] = {i.qos_profile.durability for i in infos}
    assert offered == {messages.STATE_TOPIC: {DurabilityPolicy.VOLATILE},
                       messages.STATE_TRUE_TOPIC: {DurabilityPolicy.TRANSIENT_LOCAL},
                       messages.CLOCK_TOPIC: {DurabilityPolicy.VOLATILE}}
