"""A rogue node on the rig's domain cannot steer the plant, and its run does not pass.

Plant, controller and recorder run as processes with one ``pairing_token``; the test's
driver node is the rogue: a plain JointState publisher with default (volatile) QoS, which
the recorder used to refuse, answering each state with -1e6 N, or flooding NaN.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import load_run
from tether_hil.cli import main
from tether_hil.offline.loop import simulate
from tether_hil.rig.supervisor import stop_process
from tether_rig import messages
from tether_sim.params import load_plant_config

TIMEOUT_S = 120.0  # three node processes start and the loop runs, on a loaded machine
# tether-hil run of 10 orbits (10,862 steps, ~17 s idle, longer under load): the rogue joins
# its domain once a node of the run has started, and is discovered within a few seconds (3
# orbits, ~5 s on an idle machine, once ended before a loaded CI run discovered it)
RUN_ORBITS = 10.0
RUN_TIMEOUT_S = 280.0  # the run, its checks and its bag (pytest's limit is 300 s)
CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
# The rogue, in this test's process, answers from a 10-deep queue at its own pace: a 150-step
# lockstep run (3 s) once ended before the rogue's first answer reached the plant.
STEPS = 500
TOKEN = 'run-test-pairing'
WARN = 1
FLOOD = 20  # NaN commands per state
ROGUES = {'answer': (-1e6, 1), 'nan_flood': (math.nan, FLOOD)}
# subscriptions that match a volatile reliable publisher of commands: the plant's, and the
# recorder's reliable-volatile and best-effort ones (its transient-local one does not)
ROGUE_MATCHES = 3


def start_rogue(node: Node, rogue: str) -> list[int]:
    """``node`` answers each state as ``ROGUES[rogue]`` says, with default (volatile) QoS;
    the list of the stamps it answered."""
    tension, copies = ROGUES[rogue]
    commands = node.create_publisher(JointState, messages.COMMAND_TOPIC, 10)
    answered: list[int] = []

    def answer(state: JointState) -> None:
        msg = JointState(name=[messages.COMMAND_JOINT], effort=[tension])
        msg.header = state.header  # a copied header does not carry the controller's seal
        for _ in range(copies):
            commands.publish(msg)
        answered.append(messages.stamp_to_ns(state.header.stamp))

    def subscribe_when_matched() -> None:
        # The rogue subscribes to the states (one of the plant's wait_for_subscribers) only
        # once the plant's and the recorder's command subscriptions have matched it: a
        # lockstep run of STEPS is over sooner than a late publisher is discovered.
        if commands.get_subscription_count() >= ROGUE_MATCHES and not timer.is_canceled():
            timer.cancel()
            node.create_subscription(JointState, messages.STATE_TOPIC, answer, 10)

    timer = node.create_timer(0.05, subscribe_when_matched)
    return answered


def run_with_rogue(driver, start_node, params_file, tmp_path, rogue: str, **clock):
    """Run the rig for ``STEPS`` with the rogue answering (``clock``: mode, time_scale);
    (params file, bag, plant)."""
    path = params_file(shared={'pairing_token': TOKEN, **clock},
                       plant={'stop_after_steps': STEPS, 'wait_for_subscribers': 3})
    start_rogue(driver.node, rogue)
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
                                      mode='realtime', time_scale=500.0)
    run = assert_bag_check_fails_on_integrity_only(bag_dir)
    nominal = -load_plant_config(path).system.nominal_tension_magnitude()
    assert set(run.requested[1:].tolist()) <= set(run.commands.tolist()) | {nominal}
    assert np.isfinite(run.requested).all() and run.requested.min() > -1e6


def child_domain_id(pid: int, timeout: float) -> int:
    """ROS_DOMAIN_ID in the environment of a child of ``pid`` (``tether-hil run`` reserves
    its own domain for its nodes), once one has started."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for stat in Path('/proc').glob('[0-9]*/stat'):
            try:
                ppid = int(stat.read_text().rsplit(')', 1)[1].split()[1])
                if ppid != pid:
                    continue
                env = (stat.parent / 'environ').read_bytes().split(b'\0')
            except (OSError, IndexError, ValueError):
                continue
            for entry in env:
                if entry.startswith(b'ROS_DOMAIN_ID='):
                    return int(entry.split(b'=', 1)[1])
        time.sleep(0.05)
    pytest.fail(f'no node of tether-hil run (pid {pid}) started within {timeout:g} s')


@pytest.mark.parametrize('rogue', ROGUES)
def test_a_run_with_a_rogue_on_its_domain_exits_4(tmp_path, rogue):
    """``tether-hil run`` with a rogue on its domain (-1e6 N for each state, or a NaN
    flood): the trajectory is still the offline one, and the run fails with exit status 4."""
    bag_dir = tmp_path / 'run'
    run = subprocess.Popen(
        [sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file', str(CONFIG),
         '--orbits', str(RUN_ORBITS), '--bag', str(bag_dir), '--json', '--no-plot'],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    context = Context()
    try:
        rclpy.init(context=context, domain_id=child_domain_id(run.pid, TIMEOUT_S))
        node = Node('rogue', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        answered = start_rogue(node, rogue)
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while run.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        out, err = run.communicate(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        stop_process(run, 90.0)  # only if still running: SIGINT stops its nodes
        context.try_shutdown()
    assert answered, 'the rogue heard no state: the run ended before it was discovered'
    assert run.returncode == 4, err
    assert 'foreign command(s) on tether/tension_command' in err
    result = json.loads(out)
    assert int(result['plant.foreign_commands']) > 0 and result['foreign_commands'] > 0
    assert result['recorded_foreign_commands'] > 0
    recorded = load_run(bag_dir)
    plant = load_plant_config(CONFIG)
    offline = simulate(plant, derive(load_controller_config(CONFIG)), recorded.states.shape[0] - 1)
    assert np.array_equal(recorded.true_states, offline.states)
    assert main(['bag', 'check', str(bag_dir)]) == 1
