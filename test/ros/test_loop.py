"""Plant and controller nodes in lockstep: the HIL loop reproduces the offline simulation."""
from __future__ import annotations

from sensor_msgs.msg import JointState

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.offline.loop import simulate
from tether_rig import messages
from tether_sim.params import load_plant_config

TIMEOUT_S = 60.0
STEPS = 3000


def test_lockstep_loop_is_the_offline_simulation(driver, start_node, params_file):
    path = params_file()
    config = load_plant_config(path)
    offline = simulate(config, derive(load_controller_config(path)), STEPS)
    period_ns = round(config.control_period * messages.NS_PER_S)
    seen: dict[int, tuple] = {}

    def record(msg: JointState) -> None:
        stamp, state, _ = messages.msg_to_state(msg)
        seen[stamp // period_ns] = state

    driver.subscribe(messages.STATE_TOPIC, record)
    start_node('plant', path)
    # The plant re-sends state 0 until answered: once it reaches this process, no state
    # of the loop can be published before this subscription is matched.
    driver.spin_until(lambda: 0 in seen, TIMEOUT_S, 'the initial state')
    start_node('controller', path)
    driver.spin_until(lambda: len(seen) > 10, TIMEOUT_S, 'the loop to start')
    driver.spin_until(lambda: max(seen) >= STEPS, TIMEOUT_S, f'{STEPS} steps')
    checked = [k for k in sorted(seen) if k <= STEPS]
    assert len(checked) > STEPS // 2
    mismatched = [k for k in checked if seen[k] != tuple(offline.states[k])]
    assert not mismatched, f'{len(mismatched)} states differ, first at step {mismatched[0]}'


def test_unphysical_state_stops_the_plant(driver, start_node, params_file):
    """phi starts 0.2 deg below the 85 deg limit and moving: the first step passes it."""
    path = params_file(plant={'initial_offset': [1.48, 0.01, 0.0, 0.0, 0.0, 0.0]})
    commands = driver.publisher(messages.COMMAND_TOPIC)
    driver.subscribe(messages.STATE_TOPIC, lambda m: commands.publish(
        driver.command(-40.0, messages.stamp_to_ns(m.header.stamp))))
    plant = start_node('plant', path)
    level, message, _ = driver.status('tether_plant', lambda lvl, msg, v: lvl == 2, TIMEOUT_S,
                                      'level ERROR')
    assert 'integration stopped at step 0' in message and 'singular' in message
    assert plant.wait(TIMEOUT_S) == 1
    assert 'Traceback' not in plant.output()
