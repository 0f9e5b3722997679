"""What the plant offers: ``/clock`` and the states volatile (a node that joins late gets
the present, not the history: ``test_late_subscriber.py``)."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy

from tether_rig import messages

STATE_WAIT_S = 30.0  # the plant's start on a loaded machine


def test_the_plant_offers_the_clock_and_the_states_volatile(
        driver, start_node, params_file):
    start_node('plant', params_file(shared={'mode': 'realtime', 'time_scale': 2.0}))
    offered = {}
    for topic in (messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC, messages.CLOCK_TOPIC):
        name = '/' + topic.lstrip('/')
        infos = driver.spin_until(lambda: driver.node.get_publishers_info_by_topic(name),
                                  STATE_WAIT_S, f'the plant\'s publisher on {name}')
        offered[topic] = {i.qos_profile.durability for i in infos}
    assert offered == {topic: {DurabilityPolicy.VOLATILE} for topic in offered}
