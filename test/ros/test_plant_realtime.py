"""The plant node in realtime mode: zero-order hold, fail-safe and its recovery."""
from __future__ import annotations

import os
import re
import signal
import time

import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import load_run
from tether_hil.bag import read_bag
from tether_rig import messages
from tether_sim.params import load_plant_config

TIMEOUT_S = 30.0
OK, WARN = 0, 1
TIME_SCALE = 200.0  # with the 5 s control period: 40 steps per wall-clock second


def test_fail_safe_without_commands_and_recovery(driver, start_node, params_file):
    path = params_file(shared={'mode': 'realtime', 'time_scale': TIME_SCALE},
                       plant={'command_timeout': 30.0})
    commands = driver.publisher(messages.COMMAND_TOPIC)
    received: list[tuple[int, float]] = []
    answering = [False]

    def on_state(msg: JointState) -> None:
        stamp = messages.stamp_to_ns(msg.header.stamp)
        received.append((stamp, time.monotonic()))
        if answering[0]:
            commands.publish(driver.command(-40.0, stamp))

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


def test_controller_killed_and_restarted_mid_run(driver, start_node, params_file, tmp_path):
    """Plant, controller and recorder as processes; the controller is stopped (SIGSTOP), then
    killed mid-run.

    The plant goes fail-safe once the last command is older than command_timeout, keeps
    stepping and recording, and leaves fail-safe when the restarted controller answers;
    the bag is intact (every replay check passes) and records the episode.
    """
    timeout_s, period_ns = 30.0, 5 * messages.NS_PER_S
    path = params_file(shared={'mode': 'realtime', 'time_scale': TIME_SCALE},
                       plant={'command_timeout': timeout_s, 'wait_for_subscribers': 2})
    commands: list[int] = []
    driver.subscribe(messages.COMMAND_TOPIC,
                     lambda m: commands.append(messages.stamp_to_ns(m.header.stamp)))
    bag_dir = tmp_path / 'bag'
    recorder = start_node('recorder', path, '-p', f'bag_path:={bag_dir}',
                          '-p', 'use_sim_time:=true')
    controller = start_node('controller', path)
    plant = start_node('plant', path)
    driver.spin_until(lambda: len(commands) > 20, TIMEOUT_S, 'the loop running')
    driver.diagnostics.clear()  # before the stop: the fail-safe report can come fast
    os.kill(controller.pid, signal.SIGSTOP)  # frozen: its DDS endpoints stay matched
    level, _, values = driver.status('tether_plant', lambda lvl, msg, v: v['fail_safe'] == 'True',
                                     TIMEOUT_S, 'fail_safe True')
    controller.popen.kill()  # SIGKILL ends a stopped process too
    controller.popen.wait(TIMEOUT_S)
    last_command = max(commands)
    entered = int(values['stamp_ns'])
    assert level == WARN
    start_node('controller', path)
    driver.diagnostics.clear()
    level, _, values = driver.status('tether_plant', lambda lvl, msg, v: v['fail_safe'] == 'False',
                                     TIMEOUT_S, 'fail_safe False after the restart')
    resumed = int(values['stamp_ns'])
    driver.spin_until(lambda: max(commands) > resumed + 10 * period_ns, TIMEOUT_S,
                      'control after the restart')
    # End the run from the plant: it then waits until the recorder has every message (a
    # recorder that lags behind a SIGINTed plant would miss the end of the run).
    last_step = max(commands) // period_ns + 40  # ~1 s ahead at 40 steps per second
    result, = driver.set_parameters('tether_plant', [Parameter('stop_after_steps',
                                                               value=int(last_step))])
    assert result.successful, result.reason
    assert plant.wait(TIMEOUT_S) == 0
    assert recorder.stop() == 0  # SIGINT finalises the bag
    assert 'paired with a new controller instance' in plant.output()  # not refused: foreign
    assert 'foreign' not in plant.output()

    run = load_run(bag_dir)
    findings = check_run(run)
    assert all(f.ok for f in findings), [f.line() for f in findings]
    final = int(re.search(r'stopped after (\d+) steps', plant.output()).group(1))
    assert final >= last_step
    assert run.state_stamps_ns[-1] == final * period_ns  # recorded to the end
    gap = (run.command_stamps_ns > last_command) & (run.command_stamps_ns < entered)
    assert not gap.any()  # no command while the controller was dead
    # The fail-safe as the bag has it: the first nominal tension requested after the last
    # command (the plant's report of it, ``entered``, can come a step later).
    nominal = nominal_tension(path)
    k = int(np.flatnonzero((run.state_stamps_ns > last_command)
                           & (run.requested == nominal))[0]) - 1
    assert run.state_stamps_ns[k] <= entered
    assert run.requested[k + 1] == run.requested[k + 2] == nominal
    # The last command the plant held (the one it requested over the step before; the
    # driver may have seen a later one the kill cut off on its way to the plant) covers
    # the steps starting up to command_timeout after its state, and no more.
    held = run.command_stamps_ns[run.commands == run.requested[k]]
    assert held.size == 1
    assert timeout_s * messages.NS_PER_S < int(run.state_stamps_ns[k]) - int(held[0]) \
        <= timeout_s * messages.NS_PER_S + period_ns
    plant_levels = [(values['fail_safe'], level) for name, level, _, values in
                    diagnostics_in(bag_dir) if name == 'tether_plant']
    assert ('True', WARN) in plant_levels
    assert plant_levels.index(('True', WARN)) < len(plant_levels) - 1 - \
        plant_levels[::-1].index(('False', OK))  # an OK report after the fail-safe one


def nominal_tension(path) -> float:
    return -load_plant_config(path).system.nominal_tension_magnitude()


def diagnostics_in(bag_dir) -> list:
    return [entry for m in read_bag(bag_dir).messages
            if m.topic == messages.DIAGNOSTICS_TOPIC
            for entry in messages.diagnostics_values(
                messages.deserialize(m.data, messages.DIAGNOSTICS_TOPIC))]


def test_command_timeout_changed_at_run_time_takes_effect(driver, start_node, params_file):
    """No commands: with 1e6 s the nominal tension is held without fail-safe; lowered to
    30 s at run time, the plant enters fail-safe (the hold uses the new timeout)."""
    path = params_file(shared={'mode': 'realtime', 'time_scale': TIME_SCALE},
                       plant={'command_timeout': 1e6})
    driver.subscribe(messages.STATE_TOPIC, lambda msg: None)  # the plant waits for one
    start_node('plant', path)
    driver.status('tether_plant', lambda lvl, msg, v: int(v['step']) > 20, TIMEOUT_S,
                  'steps without commands')
    assert not any(v['fail_safe'] == 'True' for name, _, _, v in driver.diagnostics
                   if name == 'tether_plant')
    result, = driver.set_parameters('tether_plant', [Parameter('command_timeout', value=30.0)])
    assert result.successful, result.reason
    level, _, _ = driver.status('tether_plant', lambda lvl, msg, v: v['fail_safe'] == 'True',
                                TIMEOUT_S, 'fail_safe True after the change')
    assert level == WARN
