"""The loop's nodes carry no QoS event handlers (tether_rig.runtime.RigNode); a peer that
cannot talk to them is still reported: WARN on /diagnostics, naming topic, peer and reason,
for as long as it is on the graph."""
from __future__ import annotations

import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tether_rig import messages

TIMEOUT_S = 30.0
WARN = 1
OK = 0
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
DEADLINE = QoSProfile(depth=10, deadline=Duration(seconds=1))  # the rig offers none


def conflict(level: int, values: dict) -> bool:
    return level == WARN and values.get('qos_conflicts') == '1'


# (node, topic, the peer: 'publisher' or 'subscriber', its type and QoS, the reason)
CASES = {
    'best-effort command publisher': ('plant', messages.COMMAND_TOPIC, 'publisher',
                                      JointState, BEST_EFFORT,
                                      'Best effort publisher and reliable subscription'),
    'state reader asking a deadline': ('plant', messages.STATE_TOPIC, 'subscriber',
                                       JointState, DEADLINE,
                                       'Subscription deadline is less than publisher deadline'),
    'best-effort state publisher': ('controller', messages.STATE_TOPIC, 'publisher',
                                    JointState, BEST_EFFORT,
                                    'Best effort publisher and reliable subscription'),
    'a String on the state topic': ('controller', messages.STATE_TOPIC, 'publisher',
                                    String, messages.rig_qos(),
                                    'type std_msgs/msg/String, not sensor_msgs/msg/JointState'),
}


@pytest.mark.parametrize('case', CASES)
def test_a_peer_that_cannot_talk_to_the_node_is_reported_while_it_lasts(
        driver, start_node, params_file, case):
    name, topic, role, msg_type, qos, reason = CASES[case]
    start_node(name, params_file())
    node_name = f'tether_{name}'
    driver.status(node_name, lambda level, message, values: values.get('qos_conflicts') == '0',
                  TIMEOUT_S, 'no conflict before the peer')
    create = driver.node.create_publisher if role == 'publisher' else \
        lambda t, n, q: driver.node.create_subscription(t, n, lambda msg: None, q)
    peer = create(msg_type, '/' + topic, qos)
    level, message, values = driver.status(
        node_name, lambda level, message, values: conflict(level, values), TIMEOUT_S,
        'the conflict')
    line = values['qos_conflict']
    assert line.startswith(f'/{topic}: {role} /{driver.node.get_name()}: ')
    assert line.endswith(reason)
    assert message == f'QoS or type conflict: {line}'
    (driver.node.destroy_publisher if role == 'publisher' else
     driver.node.destroy_subscription)(peer)
    driver.diagnostics.clear()
    level, _, values = driver.status(
        node_name, lambda level, message, values: values.get('qos_conflicts') == '0',
        TIMEOUT_S, 'the conflict gone with the peer')
    assert level == OK and values['qos_conflict'] == 'none'
