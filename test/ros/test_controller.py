"""The controller node, driven by a scripted state publisher in the test process."""
from __future__ import annotations

import math
import random
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from tether_controller.law import derive
from tether_controller.params import ControllerConfig, controller_values
from tether_rig import messages
from tether_sim.params import PlantConfig, load_plant_config

TIMEOUT_S = 30.0
WARN = 1
PERIOD_NS = 5 * messages.NS_PER_S


class ScriptedStates:
    """Publishes one state at a time and collects the commands that answer it."""

    def __init__(self, driver) -> None:
        self.driver = driver
        self.states = driver.publisher(messages.STATE_TOPIC)
        self.commands: list[tuple[int, float]] = []
        answers = driver.subscribe(messages.COMMAND_TOPIC,
                                   lambda m: self.commands.append(messages.msg_to_command(m)))
        driver.wait_matched(self.states)
        driver.spin_until(lambda: answers.get_publisher_count() > 0, TIMEOUT_S,
                          'the controller\'s command publisher')

    def ask(self, msg: JointState) -> tuple[int, float]:
        """Publish ``msg``, sealed as the plant seals a state (rig.yaml sets no token), and
        return the one command that answers it."""
        seen = len(self.commands)
        messages.seal_state(msg, '', messages.STATE_TOPIC)
        self.states.publish(msg)
        self.driver.spin_until(lambda: len(self.commands) > seen, TIMEOUT_S,
                               f'the command for t = {msg.header.stamp.sec} s')
        return self.commands[-1]


def sample_states(config: PlantConfig, n: int) -> list[tuple]:
    rng = random.Random(7)
    eq = config.system.equilibrium_state()
    scale = (0.2, 2e-4, 0.05, 5e-5, 50.0, 0.05)
    return [tuple(float(e + s * rng.uniform(-1.0, 1.0)) for e, s in zip(eq, scale))
            for _ in range(n)]


TUNED = yaml.safe_load((Path(__file__).resolve().parents[2] / 'config' / 'tuned.yaml')
                       .read_text())['/**/tether_controller']['ros__parameters']
LAW_VARIANTS = {  # controller overrides of rig.yaml
    'centre_manifold': {},
    'scheduled': {'law': 'scheduled', 'decay_per_orbit': None, 'schedule_fraction': 0.8,
                  'n_bar_max': 1.0e8},
    'tuned': TUNED,  # config/tuned.yaml, as tether-hil tune wrote it
}


@pytest.mark.parametrize('variant', LAW_VARIANTS)
def test_commands_are_the_pure_law_bit_for_bit(driver, start_node, params_file, variant):
    path = params_file(controller=LAW_VARIANTS[variant])
    law = derive(ControllerConfig.from_values(controller_values(path)))
    controller = start_node('controller', path)
    rig = ScriptedStates(driver)
    states = sample_states(load_plant_config(path), 30)
    for k, state in enumerate(states):
        stamp, tension = rig.ask(messages.state_to_msg(state, k * PERIOD_NS, -40.0))
        assert stamp == k * PERIOD_NS
        assert tension == law.command(state)[0]  # exact: same code, same float64 inputs
    driver.spin_for(0.3)
    assert len(rig.commands) == len(states)  # one command per state, no extras
    assert controller.stop() == 0  # SIGINT: a clean exit


def test_non_finite_or_implausible_state_gets_the_nominal_tension(driver, start_node, params_file):
    path = params_file()
    law = derive(ControllerConfig.from_values(controller_values(path)))
    controller = start_node('controller', path)
    rig = ScriptedStates(driver)
    state = list(load_plant_config(path).system.equilibrium_state())
    state[0] = math.nan
    stamp, tension = rig.ask(messages.state_to_msg(state, 3 * PERIOD_NS, -40.0))
    assert (stamp, tension) == (3 * PERIOD_NS, law.nominal_tension())
    implausible = [(5, 0, 1.49), (6, 4, -5.0)]  # |phi| at the 85 deg limit, l < 0
    for k, index, value in implausible:
        bad = list(state)
        bad[0], bad[index] = 0.0, value
        assert rig.ask(messages.state_to_msg(bad, k * PERIOD_NS, -40.0)) == \
            (k * PERIOD_NS, law.nominal_tension())
    level, message, values = driver.status(
        'tether_controller', lambda lvl, msg, v: v['fail_safe_count'] == '3', TIMEOUT_S,
        'fail_safe_count 3')
    assert level == WARN and 'fail-safe' in message
    assert values['states'] == '3'
    assert values['last_fail_safe'] == 't = 30 s: state: length = -5.0 m: a tether needs ' \
        'length > 0'
    assert 'fail-safe #1' in controller.output()  # (the log is throttled)


def test_run_time_law_change(driver, start_node, params_file):
    path = params_file()
    values = controller_values(path)
    old_law = derive(ControllerConfig.from_values(values))
    new_poles = [-2.0, -2.5, -3.0, -3.5]
    new_law = derive(ControllerConfig.from_values({**values, 'closed_loop_poles': new_poles}))
    start_node('controller', path)
    rig = ScriptedStates(driver)
    state = sample_states(load_plant_config(path), 1)[0]
    msg = messages.state_to_msg(state, 0, -40.0)
    assert old_law.command(state) != new_law.command(state)

    (refused,) = driver.set_parameters('tether_controller', [
        Parameter('closed_loop_poles', value=[-1.0, -1.5, -2.0, 0.5])])
    assert not refused.successful
    assert 'closed_loop_poles[3] = 0.5: must be < 0' in refused.reason
    assert rig.ask(msg)[1] == old_law.command(state)[0]

    (accepted,) = driver.set_parameters('tether_controller', [
        Parameter('closed_loop_poles', value=new_poles)])
    assert accepted.successful, accepted.reason
    assert rig.ask(msg)[1] == new_law.command(state)[0]


def test_states_the_plant_did_not_seal_are_counted_and_never_answered(driver, start_node,
                                                                      params_file):
    """A state stamped ahead, one sealed with another token, a sealed one with other values
    (a copied header), one on the wrong topic's seal and a malformed one: none is answered;
    each counts in ``foreign_states`` (WARN); the plant's next state is answered."""
    token = 'run-test-pairing'
    path = params_file(shared={'pairing_token': token})
    controller = start_node('controller', path)
    rig = ScriptedStates(driver)
    state = list(load_plant_config(path).system.equilibrium_state())
    wrong_token = messages.state_to_msg(state, 1 * PERIOD_NS, -40.0)
    messages.seal_state(wrong_token, 'run-another', messages.STATE_TOPIC)
    copied = messages.state_to_msg(state, 2 * PERIOD_NS, -40.0)
    messages.seal_state(copied, token, messages.STATE_TOPIC)
    copied.position[0] = 0.5
    true_seal = messages.state_to_msg(state, 3 * PERIOD_NS, -40.0)
    messages.seal_state(true_seal, token, messages.STATE_TRUE_TOPIC)
    malformed = JointState(name=['phi'], position=[0.1])
    malformed.header.stamp = messages.ns_to_stamp(4 * PERIOD_NS)
    foreign = [messages.state_to_msg(state, 1000 * PERIOD_NS, -40.0), wrong_token, copied,
               true_seal, malformed]
    for msg in foreign:
        rig.states.publish(msg)
    level, message, values = driver.status(
        'tether_controller', lambda lvl, msg, v: v['foreign_states'] == str(len(foreign)),
        TIMEOUT_S, f'foreign_states {len(foreign)}')
    assert level == WARN and 'foreign state(s)' in message
    assert rig.commands == [] and values['states'] == '0'
    sealed = messages.state_to_msg(state, 5 * PERIOD_NS, -40.0)
    messages.seal_state(sealed, token, messages.STATE_TOPIC)
    rig.states.publish(sealed)
    driver.spin_until(lambda: rig.commands, TIMEOUT_S, 'the answer to the sealed state')
    assert [stamp for stamp, _ in rig.commands] == [5 * PERIOD_NS]
    assert 'ignoring foreign state #1 ' in controller.output()
