"""Real time: the controller process is stopped mid-run, killed and restarted.

The plant must go fail-safe within ``command_timeout`` of simulation time, keep stepping,
and resume control with the new controller; the recorder, running throughout, must end up
with a valid bag that shows all of it and passes the replay checks that apply.
"""
from __future__ import annotations

import os
import signal

import numpy as np
from rclpy.parameter import Parameter

from tether_hil.bag import read_bag
from tether_hil.replay import check_controller, check_continuity, check_plant, configs, \
    load_run
from tether_sim import messages
from tether_sim.params import PLANT_NODE

TIME_SCALE = 200.0  # 5 s control period: one step per 25 ms of wall time
COMMAND_TIMEOUT_S = 30.0  # simulation time: 6 periods
TIMEOUT_S = 30.0
OK, WARN = 0, 1


def plant_status(driver, check, what):
    return driver.status(PLANT_NODE, lambda lvl, msg, v: check(lvl, v), TIMEOUT_S, what)


def test_controller_stopped_killed_and_restarted(driver, start_node, params_file, tmp_path):
    path = params_file(plant={'mode': 'realtime', 'time_scale': TIME_SCALE,
                              'command_timeout': COMMAND_TIMEOUT_S,
                              'wait_for_subscribers': 2})
    bag_dir = tmp_path / 'bag'
    sim_time = ('-p', 'use_sim_time:=true')
    recorder = start_node('recorder', path, *sim_time, '-p', f'bag_path:={bag_dir}')
    controller = start_node('controller', path, *sim_time)
    plant = start_node('plant', path)

    _, _, before = plant_status(driver, lambda lvl, v: int(v['accepted_commands']) >= 40,
                                '40 accepted commands')
    assert before['fail_safe'] == 'False'
    os.kill(controller.pid, signal.SIGSTOP)  # frozen: its DDS endpoints stay matched
    driver.diagnostics.clear()
    level, _, down = plant_status(driver, lambda lvl, v: v['fail_safe'] == 'True',
                                  'fail_safe True')
    assert level == WARN
    controller.popen.kill()  # SIGKILL works on a stopped process
    controller.wait(TIMEOUT_S)
    driver.diagnostics.clear()
    _, _, still = plant_status(driver, lambda lvl, v: int(v['step']) > int(down['step']) + 20,
                               '20 more steps without a controller')
    assert still['fail_safe'] == 'True'  # the plant keeps stepping, on the fail-safe

    start_node('controller', path, *sim_time)
    driver.diagnostics.clear()
    level, _, back = plant_status(
        driver, lambda lvl, v: v['fail_safe'] == 'False'
        and int(v['accepted_commands']) > int(still['accepted_commands']) + 40,
        'fail_safe False and 40 more accepted commands')
    assert level == OK
    # end the run from the plant, which then waits until the recorder has every message
    result, = driver.set_parameters(PLANT_NODE, [Parameter(
        'stop_after_steps', value=int(back['step']) + 100)])
    assert result.successful, result.reason
    assert plant.wait(TIMEOUT_S) == 0
    assert recorder.stop() == 0  # SIGINT finalises the bag

    run = load_run(bag_dir)
    plant_config, law = configs(run)
    period_ns = round(plant_config.control_period * messages.NS_PER_S)
    stamps = run.command_stamps_ns
    gap = int(np.argmax(np.diff(stamps)))
    last_before, first_after = stamps[gap], stamps[gap + 1]
    assert np.all(np.diff(stamps[:gap + 1]) > 0) and first_after - last_before > 20 * period_ns
    # the step that first held the nominal tension started no later than command_timeout
    # (plus the step in progress) after the last command that came
    nominal = law.nominal_tension()
    held_nominal = run.state_stamps_ns[1:][(run.applied[1:] == nominal)
                                           & (run.state_stamps_ns[1:] > last_before)]
    started = held_nominal[0] - period_ns
    assert started - last_before <= round(COMMAND_TIMEOUT_S * messages.NS_PER_S) + period_ns
    # control resumed: after the gap the plant applies the new controller's commands again
    assert run.state_stamps_ns[-1] == (int(back['step']) + 100) * period_ns  # all recorded
    assert np.all(run.applied[-50:] != nominal)

    bag = read_bag(bag_dir)  # a valid, finalised bag with the episode on /diagnostics
    levels = {lvl for topic, data in ((m.topic, m.data) for m in bag.messages)
              if topic == messages.DIAGNOSTICS_TOPIC
              for name, lvl, _, _ in messages.diagnostics_values(
                  messages.deserialize(data, topic)) if name == PLANT_NODE}
    assert {OK, WARN} <= levels
    findings = check_continuity(run, period_ns) + [check_controller(run, law),
                                                   check_plant(run, plant_config, period_ns)]
    assert all(f.ok for f in findings), [f.line() for f in findings]
    print(f'watchdog: last command at {last_before / 1e9:g} s, fail-safe step from '
          f'{started / 1e9:g} s, commands again from {first_after / 1e9:g} s')
