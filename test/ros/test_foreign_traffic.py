"""Other nodes on the rig's state topics and ``/clock`` (issue 23): a rogue rclpy node in
this test's process, on the run's domain (``--domain-id``: this session's), started before
the run so that it is discovered while the run starts up.

- fake states (volatile, stamped ahead) on ``tether/state`` and ``tether/state_true``: the
  controller ignores them and counts them, the recorder records them, the plant is not
  steered, the run exits 4 and ``bag check`` fails ``state integrity`` alone;
- ``/clock`` values no ``Time`` can hold (``sec`` = -1), huge ones and ``nanosec`` beyond a
  second: no node crashes, the bag keeps the plant's order, the run exits 4 naming the
  second clock.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import load_run
from tether_hil.bag import read_bag
from tether_hil.cli import main
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.rig.supervisor import stop_process
from tether_rig import messages
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
ORBITS = 1.0  # 1,086 steps: seconds of a loop, after several of start-up
# the second clock's runs: the plant sees a publisher from its graph, which a new
# participant learns within about a second, or after the 2 s of a 1-orbit loop (idle)
CLOCK_ORBITS = 4.0
RUN_TIMEOUT_S = 240.0  # the run, its checks and its bag, on a loaded machine
ROGUE_PERIOD_S = 0.01  # the rogue publishes this often from before the run to its end
AHEAD_NS = 100 * 5 * messages.NS_PER_S  # fake states are stamped 100 steps ahead
HUGE = (2 ** 31 - 1, 999_999_999)  # (sec, nanosec): the largest /clock there is
CLOCKS = {'not a time, huge, nanosec beyond 1 s': ((-1, 0), HUGE, (7, 2 ** 32 - 1)),
          'huge': (HUGE,)}  # a valid time far ahead: it used to re-order the bag


def fake_state(count: int, topic: str) -> JointState:
    """A plausible state, stamped ahead of the plant, unsealed (a copied layout)."""
    msg = messages.state_to_msg([0.0, 0.0, 0.0, 0.0, 20_000.0, 0.0],
                                AHEAD_NS + count * messages.NS_PER_S, -1e6, -1e6)
    if topic == messages.STATE_TRUE_TOPIC:
        msg.header.frame_id = 'none'
    return msg


def run_with_rogue(tmp_path: Path, publish: Callable[[Node], Callable[[], None]],
                   *extra: str, orbits: float = ORBITS
                   ) -> tuple[subprocess.CompletedProcess, Path]:
    """``tether-hil run`` of ``orbits`` on this session's domain, with ``publish(node)``'s
    callable called every ``ROGUE_PERIOD_S`` from before the run until it ends."""
    bag_dir = tmp_path / 'run'
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    run = None
    try:
        node = Node('rogue', context=context)
        node.create_timer(ROGUE_PERIOD_S, publish(node))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        run = subprocess.Popen(
            [sys.executable, '-m', 'tether_hil.cli', 'run', '--params-file', str(CONFIG),
             '--orbits', str(orbits), '--bag', str(bag_dir), '--domain-id',
             os.environ['ROS_DOMAIN_ID'], '--json', '--no-plot', *extra],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while run.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=ROGUE_PERIOD_S)
        out, err = run.communicate(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        if run is not None:
            stop_process(run, 90.0)  # only if still running: SIGINT stops its nodes
        context.try_shutdown()
    return subprocess.CompletedProcess(run.args, run.returncode, out, err), bag_dir


def assert_plant_unsteered(bag_dir: Path, orbits: float = ORBITS) -> None:
    """Every step recorded, and the trajectory is the offline simulation bit for bit."""
    recorded = load_run(bag_dir)
    plant = load_plant_config(CONFIG)
    steps = recorded.states.shape[0] - 1
    offline = simulate(plant, derive(load_controller_config(CONFIG)), steps)
    assert steps == steps_for_orbits(plant, orbits)
    assert np.array_equal(recorded.true_states, offline.states)
    assert np.array_equal(recorded.requested[1:], offline.commanded)


def test_fake_states_are_ignored_recorded_and_fail_the_run_with_4(tmp_path, capsys):
    def publish(node: Node) -> Callable[[], None]:
        pubs = {topic: node.create_publisher(JointState, topic, 10)  # volatile, reliable
                for topic in (messages.STATE_TOPIC, messages.STATE_TRUE_TOPIC)}
        count = [0]

        def tick() -> None:
            count[0] += 1
            for topic, pub in pubs.items():
                pub.publish(fake_state(count[0], topic))
        return tick

    done, bag_dir = run_with_rogue(tmp_path, publish)
    assert done.returncode == 4, done.stderr
    assert 'foreign state(s) (' in done.stderr and f'on /{messages.STATE_TOPIC}' in done.stderr
    result = json.loads(done.stdout)
    assert result['controller.foreign_states'] > 0 and result['foreign_states'] > 0
    recorded = result['recorded_foreign_states']
    assert recorded[f'/{messages.STATE_TOPIC}'] > 0  # the volatile rogue is in the bag
    assert recorded[f'/{messages.STATE_TRUE_TOPIC}'] > 0
    assert result['plant.foreign_commands'] == 0  # the controller answered none of them
    assert_plant_unsteered(bag_dir)
    failed = [f for f in check_run(load_run(bag_dir)) if not f.ok]
    assert [f.check for f in failed] == ['state integrity'], [f.line() for f in failed]
    assert f'{recorded[f"/{messages.STATE_TOPIC}"]} on /{messages.STATE_TOPIC}' \
        in failed[0].detail
    capsys.readouterr()
    assert main(['bag', 'check', str(bag_dir)]) == 1
    assert 'FAIL state integrity: ' in capsys.readouterr().out


@pytest.mark.parametrize('recording, clocks', [
    ('node', 'not a time, huge, nanosec beyond 1 s'),
    ('in-process', 'not a time, huge, nanosec beyond 1 s'), ('node', 'huge')])
def test_a_second_clock_crashes_nothing_and_fails_the_run_with_4(tmp_path, capsys, recording,
                                                                 clocks):
    """/clock at -1 s, at the int32 limit and with nanosec beyond a second (or only the
    int32 limit), 100 times a second: every node lives, the bag keeps the plant's order
    (all steps, log times the plant's), and the run exits 4 naming the second clock."""
    def publish(node: Node) -> Callable[[], None]:
        pub = node.create_publisher(Clock, messages.CLOCK_TOPIC, 10)
        count = [0]

        def tick() -> None:
            count[0] += 1
            sec, nanosec = CLOCKS[clocks][count[0] % len(CLOCKS[clocks])]
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = sec, nanosec
            pub.publish(msg)
        return tick

    done, bag_dir = run_with_rogue(tmp_path, publish, '--recording', recording,
                                   orbits=CLOCK_ORBITS)
    assert done.returncode == 4, done.stderr
    assert 'Traceback' not in done.stderr and 'crashed' not in done.stderr
    assert 'publisher(s) besides the plant on its clock topic' in done.stderr
    result = json.loads(done.stdout)
    assert result['plant.foreign_clock_publishers'] >= 1
    assert 'plant finished' in done.stderr
    assert_plant_unsteered(bag_dir, CLOCK_ORBITS)
    recorded = read_bag(bag_dir)
    log_times = [m.log_time_ns for m in recorded.messages]
    assert log_times == sorted(log_times)
    assert max(log_times) == max(load_run(bag_dir).state_stamps_ns)  # the plant's time
    capsys.readouterr()
    assert main(['bag', 'check', str(bag_dir)]) == 0, capsys.readouterr().out
