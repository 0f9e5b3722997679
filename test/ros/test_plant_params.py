"""Parameters of the plant node: bad params files stop it, run-time changes are checked."""
from __future__ import annotations

import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from tether_rig import messages

EXIT_TIMEOUT_S = 30.0
TIMEOUT_S = 30.0


@pytest.mark.parametrize('section, values, named, rule', [
    ('plant', {'tension_mx': 50.0}, 'tension_mx', 'unknown parameter'),
    ('shared', {'tension_max': 'lots'}, 'tension_max', 'must be a number'),
    ('shared', {'subsatellite_mass': -500.0}, 'subsatellite_mass', 'must be a finite number > 0'),
    ('plant', {'mode': 'turbo'}, 'mode', 'must be one of lockstep, realtime'),
    ('plant', {'initial_offset': [0.1, 0.0]}, 'initial_offset', 'needs 6 numbers'),
    ('plant', {'scheduled_faults': ['controller_silent 9 3']}, 'scheduled_faults[0]',
     'needs 0 <= t_start < t_end'),
    ('plant', {'command_drop_probability': 1.0}, 'command_drop_probability',
     'must be in [0, 1)'),
    ('plant', {'sensor_bias': [0.1, 0, 0, 0, 0, 0]}, 'cannot start', 'same type'),
], ids=['unknown', 'wrong-type', 'out-of-range', 'bad-choice', 'short-array',
        'scheduled-fault', 'fault-range', 'mixed-list-rcl'])
def test_bad_params_file_exits_naming_the_parameter(start_node, params_file, section,
                                                    values, named, rule):
    plant = start_node('plant', params_file(**{section: values}))
    assert plant.wait(EXIT_TIMEOUT_S) == 2
    out = plant.output()
    assert named in out and rule in out, out
    assert 'Traceback' not in out


def test_integer_for_a_float_is_accepted(driver, start_node, params_file):
    commands = driver.publisher(messages.COMMAND_TOPIC)
    stamps: list[int] = []

    def answer(msg: JointState) -> None:
        stamps.append(messages.stamp_to_ns(msg.header.stamp))
        commands.publish(driver.command(-40, stamps[-1]))

    driver.subscribe(messages.STATE_TOPIC, answer)
    plant = start_node('plant', params_file(shared={'control_period': 2, 'tension_max': 100}))
    driver.spin_until(lambda: max(stamps, default=0) >= 2 * messages.NS_PER_S, TIMEOUT_S,
                      'the state after one 2 s step')
    assert plant.running()
    assert sorted(set(stamps))[:2] == [0, 2 * messages.NS_PER_S]


def test_run_time_changes_are_checked(driver, start_node, params_file):
    plant = start_node('plant', params_file())
    (physics,) = driver.set_parameters('tether_plant', [Parameter('orbit_radius', value=7e6)])
    assert not physics.successful
    assert 'restart the plant to change orbit_radius' in physics.reason
    driver.spin_until(lambda: 'parameter change refused, old values kept: restart the plant '
                      'to change orbit_radius' in plant.output(), TIMEOUT_S,
                      'the plant to log the refusal')
    (bad,) = driver.set_parameters('tether_plant', [Parameter('command_timeout', value=-1.0)])
    assert not bad.successful and 'command_timeout = -1.0: must be > 0' in bad.reason
    (wrong_type,) = driver.set_parameters('tether_plant',
                                          [Parameter('command_timeout', value='soon')])
    assert not wrong_type.successful and 'command_timeout' in wrong_type.reason
    (clock,) = driver.set_parameters('tether_plant', [Parameter('time_scale', value=3)])
    assert not clock.successful and 'time_scale = 3.0: set at start-up only' in clock.reason
    (good,) = driver.set_parameters('tether_plant', [Parameter('command_timeout', value=3)])
    assert good.successful, good.reason
    assert plant.running()


def test_refused_changes_are_logged_with_the_reason(driver, start_node, params_file):
    """The plant, as the controller, logs a refused change at WARN with the reason; neither
    lets pairing_token change under a running loop."""
    plant = start_node('plant', params_file())
    controller = start_node('controller', params_file())
    (refused,) = driver.set_parameters('tether_plant', [Parameter('orbit_radius', value=7e6)])
    assert not refused.successful
    line = f'parameter change refused, old values kept: {refused.reason}'
    driver.spin_until(lambda: line in plant.output(), TIMEOUT_S, 'the WARN line')
    assert '[WARN] [' in plant.output().split(line)[0].splitlines()[-1]
    for node, process in (('tether_plant', plant), ('tether_controller', controller)):
        (token,) = driver.set_parameters(node, [Parameter('pairing_token', value='run-new')])
        assert not token.successful and 'pairing_token' in token.reason, node
        driver.spin_until(lambda: token.reason in process.output(), TIMEOUT_S,
                          f'the {node} WARN line')


@pytest.mark.parametrize('values, rule', [
    ({'k1': 0.0, 'k2': 0.0, 'k3': 0.0, 'k4': 0.0, 'closed_loop_poles': None}, 'not Hurwitz'),
    ({'n_bar': -1.0e5, 'decay_per_orbit': None}, 'needs n_bar >'),
], ids=['non-hurwitz', 'lambda-positive'])
def test_controller_refuses_a_law_that_cannot_work(start_node, params_file, values, rule):
    controller = start_node('controller', params_file(controller=values))
    assert controller.wait(EXIT_TIMEOUT_S) == 2
    out = controller.output()
    assert 'invalid parameters' in out and rule in out, out
    assert 'Traceback' not in out
