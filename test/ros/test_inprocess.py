"""Recording in the plant's process (``tether-hil run --recording in-process``,
:mod:`tether_hil.rig.inprocess`): the bag holds every state and command of the run and passes
``bag check``; a foreign publisher is recorded and flagged; a run stopped by SIGINT or
killed by SIGKILL leaves no node and a finalised bag."""
from __future__ import annotations

import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from sensor_msgs.msg import JointState

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import load_run
from tether_hil.bag import read_bag
from tether_hil.cli import main
from tether_hil.offline.loop import simulate
from tether_hil.rig.supervisor import Supervisor, followers
from tether_rig import messages
from tether_rig.names import RECORDER_NODE, ROS_PARAMETERS
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
RUN_TIMEOUT_S = 200.0  # start-up, one orbit (1,086 steps) and the checks, on a loaded machine
RUN_GRACE_S = 90.0
STEPS = 150
TOKEN = 'in-process-test-pairing'
WARN = 1
ROGUE_TENSION = -1e6


def run_args(bag_dir: Path, orbits: str) -> list[str]:
    return [sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file', str(CONFIG),
            '--orbits', orbits, '--bag', str(bag_dir), '--no-plot',
            '--recording', 'in-process']


def last_line(output: str) -> str:
    return [line for line in output.splitlines() if line.strip()][-1]


def test_in_process_run_holds_every_state_and_command(tmp_path):
    bag_dir = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', run_args(bag_dir, '1'))
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    assert code == 0, run.output()
    logs = bag_dir.with_name('bag.logs')
    assert sorted(p.name for p in logs.glob('*.log')) == ['controller.log', 'plant.log']
    recorded = load_run(bag_dir)
    steps = 1086
    assert recorded.states.shape[0] == steps + 1  # every state, once
    answered = set(recorded.state_stamps_ns[:-1].tolist())
    assert set(recorded.command_stamps_ns.tolist()) >= answered  # every command
    assert recorded.foreign_commands == 0
    failed = [f.line() for f in check_run(recorded) if not f.ok]
    assert failed == []
    offline = simulate(load_plant_config(CONFIG), derive(load_controller_config(CONFIG)), steps)
    assert np.array_equal(recorded.true_states, offline.states)
    # the bag holds what went on the wire: the plant's state bytes decode to those states
    topics = read_bag(bag_dir).topics
    assert {'/clock', '/tether/state', '/tether/state_true', '/tether/tension_command',
            '/diagnostics'} <= set(topics)
    assert main(['bag', 'check', str(bag_dir)]) == 0


def in_process_params(params_file, bag_dir: Path, **plant) -> Path:
    """rig.yaml with ``plant`` values and the recorder's section: one file for the process
    (a ``-p`` would reach both of its nodes)."""
    path = params_file(shared={'pairing_token': TOKEN}, plant=plant)
    doc = yaml.safe_load(path.read_text())
    doc[RECORDER_NODE] = {ROS_PARAMETERS: {'bag_path': str(bag_dir)}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_a_foreign_publisher_is_recorded_and_flagged_in_process(driver, start_node,
                                                                params_file, tmp_path):
    """A rogue with default (reliable, volatile) QoS answers each state with -1e6 N: the
    plant refuses it, its commands are in the bag (the plant records what it receives) and
    ``bag check`` fails on command integrity alone."""
    bag_dir = tmp_path / 'bag'
    path = in_process_params(params_file, bag_dir, stop_after_steps=STEPS,
                             wait_for_subscribers=2)
    commands = driver.node.create_publisher(JointState, messages.COMMAND_TOPIC, 10)

    def answer(state: JointState) -> None:
        msg = JointState(name=[messages.COMMAND_JOINT], effort=[ROGUE_TENSION])
        msg.header = state.header  # a copied header does not carry the controller's seal
        commands.publish(msg)

    def subscribe_when_matched() -> None:
        # the rogue counts among the plant's wait_for_subscribers only once the plant's
        # command subscription has matched it
        if commands.get_subscription_count() >= 1 and not timer.is_canceled():
            timer.cancel()
            driver.node.create_subscription(JointState, messages.STATE_TOPIC, answer, 10)

    timer = driver.node.create_timer(0.05, subscribe_when_matched)
    start_node('controller', path, '-p', 'use_sim_time:=true')
    plant = start_node('plant_recorder', path)
    driver.spin_until(lambda: not plant.running(), RUN_TIMEOUT_S,
                      f'the plant to run {STEPS} steps')
    assert plant.wait(0) == 0, plant.output()  # it finalised the bag itself
    assert 'refusing foreign command #1 ' in plant.output()
    recorded = load_run(bag_dir)
    assert recorded.foreign_commands > 0
    assert recorded.first_foreign.startswith(f'T = {[ROGUE_TENSION]!r} N')
    failed = [f.check for f in check_run(recorded) if not f.ok]
    assert failed == ['command integrity']  # the trajectory itself is the controller's
    offline = simulate(load_plant_config(path), derive(load_controller_config(path)), STEPS)
    assert np.array_equal(recorded.true_states, offline.states)
    assert main(['bag', 'check', str(bag_dir)]) == 1


def assert_finalised(bag_dir: Path) -> None:
    recorded = read_bag(bag_dir)  # finalised: the seeking reader opens it
    assert recorded.recovered is None
    assert recorded.topics['/tether/state'].message_count > 100
    run = load_run(bag_dir)
    assert math.isfinite(run.states[-1, 0])


def test_a_sigint_to_an_in_process_run_finalises_its_bag(tmp_path, wait_running):
    bag_dir = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', run_args(bag_dir, '20'))
        wait_running(run, bag_dir, RUN_TIMEOUT_S)
        run.popen.send_signal(signal.SIGINT)
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    assert code == 3, run.output()
    assert 'interrupted (Ctrl-C)' in run.output()
    assert_finalised(bag_dir)
    plant_log = bag_dir.with_name('bag.logs') / 'plant.log'
    assert 'closed: ' in plant_log.read_text()  # the recorder's last line


def test_a_killed_in_process_run_leaves_no_node_and_a_finalised_bag(tmp_path, wait_running):
    bag_dir = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', run_args(bag_dir, '20'))
        wait_running(run, bag_dir, RUN_TIMEOUT_S)
        assert len(followers(run.pid)) == 2  # controller, plant with the recorder
        run.popen.kill()
        assert run.wait(RUN_TIMEOUT_S) == -signal.SIGKILL
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while followers(run.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not followers(run.pid)
    assert_finalised(bag_dir)
    for log in bag_dir.with_name('bag.logs').glob('*.log'):
        assert 'SIGTERM received' in log.read_text(), log.read_text()  # PR_SET_PDEATHSIG


def test_a_killed_plant_process_fails_the_run_with_3_and_leaves_a_bag_to_recover(
        tmp_path, wait_running):
    bag_dir = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=RUN_GRACE_S) as supervisor:
        run = supervisor.start('run', run_args(bag_dir, '20'))
        wait_running(run, bag_dir, RUN_TIMEOUT_S)
        (plant,) = [pid for pid, argv in followers(run.pid).items()
                    if 'tether_hil.rig.inprocess' in argv]
        os.kill(plant, signal.SIGKILL)
        code = run.wait(RUN_TIMEOUT_S)
        assert not followers(run.pid)
    line = last_line(run.output())
    assert code == 3, run.output()
    assert line.startswith('tether-hil: failed: plant exited early with status -9: '
                           'killed by signal 9 (SIGKILL)'), line
    assert 'tether-hil bag recover' in line
    assert main(['bag', 'recover', str(bag_dir)]) == 0
    assert load_run(bag_dir).states.shape[0] > 100
