"""What the plant offers: ``/clock`` volatile (a node with ``use_sim_time`` that joins late
gets the next time, not the history), the states transient-local with their history (the
recorder may match after the plant's first state, and gets what it missed from it)."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy

from tether_rig import messages

STATE_WAIT_S = 30.0  # the plant's start on a loaded machine


def test_the_plant_offers_the_clock_volatile_and_the_states_with_their_history(
        driver, start_node, params_file):
    start_node('plant', params_file(shared={'mode': 'realtime', 'time_scale': 2.0}))
    offered = {}
    for topic in (messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC, messages.CLOCK_TOPIC):
        name = '/' + topic.lstrip('/')
        infos = driver.spin_until(lambda: driver.node.get_publishers_info_by_topic(name),
                                  STATE_WAIT_S, f'the plant\'s publisher on {name}')
        offered[topic] = {i.qos_profile.durability for i in infos}
    assert offered == {messages.STATE_TOPIC: {DurabilityPolicy.TRANSIENT_LOCAL},
                       messages.STATE_TRUE_TOPIC: {DurabilityPolicy.TRANSIENT_LOCAL},
                       messages.CLOCK_TOPIC: {DurabilityPolicy.VOLATILE}}
