"""The plant node in realtime mode: zero-order hold, fail-safe and its recovery."""
from __future__ import annotations

import time

from sensor_msgs.msg import JointState

from tether_sim import messages

TIMEOUT_S = 30.0
OK, WARN = 0, 1
TIME_SCALE = 200.0  # with the 5 s control period: 40 steps per wall-clock second


def test_fail_safe_without_commands_and_recovery(driver, start_node, params_file):
    path = params_file(plant={'mode': 'realtime', 'time_scale': TIME_SCALE,
                              'command_timeout': 30.0})
    commands = driver.publisher(messages.COMMAND_TOPIC)
    received: list[tuple[int, float]] = []
    answering = [False]

    def on_state(msg: JointState) -> None:
        stamp = messages.stamp_to_ns(msg.header.stamp)
        received.append((stamp, time.monotonic()))
        if answering[0]:
            commands.publish(messages.command_to_msg(-40.0, stamp))

    driver.subscribe(messages.STATE_TOPIC, on_state)
    plant = start_node('plant', path)
    level, message, values = driver.status(
        'tether_plant', lambda lvl, msg, v: v['fail_safe'] == 'True', TIMEOUT_S,
        'fail_safe True')
    assert level == WARN and 'fail-safe' in message
    assert int(values['stamp_ns']) > 30 * messages.NS_PER_S  # only after command_timeout

    received.clear()
    driver.spin_for(1.0)
    sim_per_wall = (received[-1][0] - received[0][0]) / messages.NS_PER_S \
        / (received[-1][1] - received[0][1])
    print(f'realtime: {sim_per_wall:.1f} simulated s per wall s (time_scale {TIME_SCALE:g})')
    assert 0.5 * TIME_SCALE < sim_per_wall < 1.2 * TIME_SCALE

    driver.wait_matched(commands)
    answering[0] = True
    driver.diagnostics.clear()
    level, _, values = driver.status(
        'tether_plant', lambda lvl, msg, v: v['fail_safe'] == 'False', TIMEOUT_S,
        'fail_safe False')
    assert level == OK
    assert int(values['accepted_commands']) > 0
    out = plant.output()
    assert 'fail-safe: no fresh tension command' in out and 'leaving fail-safe' in out
