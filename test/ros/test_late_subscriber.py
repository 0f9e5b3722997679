"""A subscriber that joins a running rig gets the present, not the history (the states are
volatile), and the plant's first state waits for its ``wait_for_nodes`` by name, not for a
count that other subscribers can make before the recorder."""
from __future__ import annotations

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from tether_rig import messages

TIMEOUT_S = 60.0  # the plant's start on a loaded machine
RECORDER = 'stand_in_recorder'


def echo_qos(node: Node, topic: str) -> QoSProfile:
    """What ``ros2 topic echo`` asks for (ros2topic's ``choose_qos``, Jazzy): reliable and
    transient-local where every publisher offers it. Deep, not echo's 5: a history sent
    to it is kept whole and taken oldest first (echo, with 5, printed the run's start when
    it took the first sample before the rest of the history had come)."""
    offered = [i.qos_profile for i in node.get_publishers_info_by_topic(topic)]
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    durable = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(depth=messages.RIG_QOS_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                      else DurabilityPolicy.VOLATILE)


def answering(driver, stamps: list[int]):
    """Subscribe the driver as the plant's controller: each state answered at once."""
    commands = driver.publisher(messages.COMMAND_TOPIC)

    def answer(msg: JointState) -> None:
        stamps.append(messages.stamp_to_ns(msg.header.stamp))
        commands.publish(driver.command(-40.0, stamps[-1]))
    return driver.subscribe(messages.STATE_TOPIC, answer)


def test_an_echo_started_mid_run_prints_the_present_state(driver, start_node, params_file):
    stamps: list[int] = []
    answering(driver, stamps)
    start_node('plant', params_file())  # lockstep, waits for this driver alone
    driver.spin_until(lambda: len(stamps) >= 200, TIMEOUT_S, '200 states answered')
    topic = '/' + messages.STATE_TOPIC
    echoed: list[int] = []
    seen_before = stamps[-1]
    driver.node.create_subscription(
        JointState, topic, lambda m: echoed.append(messages.stamp_to_ns(m.header.stamp)),
        echo_qos(driver.node, topic))
    driver.spin_until(lambda: echoed, TIMEOUT_S, 'the echo\'s first state')
    assert echoed[0] >= seen_before > 0, (echoed[:5], seen_before)  # not the run's start


def test_the_first_state_waits_for_the_named_node_not_for_the_count(driver, start_node,
                                                                    params_file):
    stamps: list[int] = []
    first = answering(driver, stamps)
    start_node('plant', params_file(plant={'wait_for_subscribers': 1,
                                           'wait_for_nodes': [RECORDER]}))
    driver.spin_until(lambda: first.get_publisher_count() > 0, TIMEOUT_S, 'the plant')
    driver.spin_for(1.0)
    assert stamps == []  # the count is made, the named node is missing: no state yet
    recorder = Node(RECORDER, context=driver.node.context)
    driver.executor.add_node(recorder)
    recorded: dict[str, list[int]] = {messages.STATE_TOPIC: [], messages.STATE_TRUE_TOPIC: []}
    for topic, got in recorded.items():
        recorder.create_subscription(
            JointState, topic, lambda m, got=got: got.append(messages.stamp_to_ns(
                m.header.stamp)), messages.rig_qos(publisher=False))
    try:
        driver.spin_until(lambda: len(recorded[messages.STATE_TOPIC]) >= 20, TIMEOUT_S,
                          'the named node\'s states')
        driver.spin_until(lambda: len(recorded[messages.STATE_TRUE_TOPIC]) >= 20, TIMEOUT_S,
                          'the named node\'s true states')
    finally:
        driver.executor.remove_node(recorder)
        recorder.destroy_node()
    assert stamps[0] == 0  # the run began once the named node had subscribed to both
    assert recorded[messages.STATE_TOPIC][0] == recorded[messages.STATE_TRUE_TOPIC][0] == 0
