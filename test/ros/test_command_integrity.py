"""A rogue node on the rig's domain cannot steer the plant, and its run does not pass.

Plant, controller and recorder run as processes with one ``pairing_token``; the test's
driver node is the rogue: a plain JointState publisher with default (volatile) QoS, which
the recorder used to refuse, answering each state with -1e6 N, or flooding NaN.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.cli import main
from tether_hil.replay import check_run, load_run
from tether_hil.simulate import simulate
from tether_rig import messages
from tether_sim.params import load_plant_config

TIMEOUT_S = 120.0  # three node processes start and the loop runs, on a loaded machine
STEPS = 150
TOKEN = 'run-test-pairing'
WARN = 1
FLOOD = 20  # NaN commands per state
ROGUES = {'answer': (-1e6, 1), 'nan_flood': (math.nan, FLOOD)}


def run_with_rogue(driver, start_node, params_file, tmp_path, rogue: str, **plant):
    """Run the rig for ``STEPS`` with the rogue answering; (params file, bag, plant)."""
    path = params_file(shared={'pairing_token': TOKEN},
                       plant={'stop_after_steps': STEPS, 'wait_for_subscribers': 3, **plant})
    tension, copies = ROGUES[rogue]
    commands = driver.node.create_publisher(JointState, messages.COMMAND_TOPIC, 10)

    def answer(state: JointState) -> None:
        msg = JointState(name=[messages.COMMAND_JOINT], effort=[tension])
        msg.header = state.header  # a copied header does not carry the controller's seal
        for _ in range(copies):
            commands.publish(msg)

    driver.node.create_subscription(JointState, messages.STATE_TOPIC, answer, 10)
    bag_dir = tmp_path / 'bag'
    recorder = start_node('recorder', path, '-p', f'bag_path:={bag_dir}',
                          '-p', 'use_sim_time:=true')
    start_node('controller', path)
    plant = start_node('plant', path)
    driver.spin_until(lambda: not plant.running(), TIMEOUT_S, f'the plant to run {STEPS} steps')
    assert plant.wait(0) == 0, plant.output()
    assert recorder.stop() == 0  # SIGINT finalises the bag
    driver.status('tether_plant', lambda lvl, msg, v: lvl == WARN and 'foreign' in msg
                  and int(v['foreign_commands']) > 0, TIMEOUT_S, 'foreign commands at WARN')
    out = plant.output()
    assert 'refusing foreign command #1 ' in out
    assert f'2 publisher(s) on {messages.COMMAND_TOPIC}: ' in out  # controller and rogue
    return path, bag_dir, plant


def assert_bag_check_fails_on_integrity_only(bag_dir):
    run = load_run(bag_dir)
    assert run.foreign_commands > 0  # the recorder recorded the volatile rogue
    failed = [f.check for f in check_run(run) if not f.ok]
    assert failed == ['command integrity']  # the trajectory itself is the controller's
    assert main(['bag', 'check', str(bag_dir)]) == 1
    return run


@pytest.mark.parametrize('rogue', ROGUES)
def test_bag_of_a_lockstep_run_with_a_rogue_fails_bag_check(driver, start_node,
                                                            params_file, tmp_path, rogue):
    """The plant refuses the rogue: the run equals the offline simulation bit for bit."""
    path, bag_dir, _ = run_with_rogue(driver, start_node, params_file, tmp_path, rogue)
    run = assert_bag_check_fails_on_integrity_only(bag_dir)
    offline = simulate(load_plant_config(path), derive(load_controller_config(path)), STEPS)
    assert np.array_equal(run.true_states, offline.states)
    assert np.array_equal(run.requested[1:], offline.commanded)


@pytest.mark.parametrize('rogue', ROGUES)
def test_bag_of_a_realtime_run_with_a_rogue_fails_bag_check(driver, start_node, params_file,
                                                            tmp_path, rogue):
    """Realtime: every tension the plant requested is one of its controller's commands."""
    path, bag_dir, _ = run_with_rogue(driver, start_node, params_file, tmp_path, rogue,
                                      mode='realtime', time_scale=200.0)
    run = assert_bag_check_fails_on_integrity_only(bag_dir)
    nominal = -load_plant_config(path).system.nominal_tension_magnitude()
    assert set(run.requested[1:].tolist()) <= set(run.commands.tolist()) | {nominal}
    assert np.isfinite(run.requested).all() and run.requested.min() > -1e6
