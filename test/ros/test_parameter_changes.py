"""Run-time parameter changes: the nodes refuse what would split the clock or cannot apply,
record what they take (tether/parameter_changes), and bag check replays a run with each
change from its step (a live tuning over DDS, lockstep and realtime)."""
from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

from tether_controller.node import ControllerNode
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import load_run
from tether_hil.cli import main
from tether_hil.rig.recorder import Recorder
from tether_rig import changes, messages
from tether_rig.names import CONTROLLER_NODE, NO_COMMAND, PLANT_NODE
from tether_sim.node import PlantNode

RIG_PARAMS = Path(__file__).with_name('rig.yaml')
PERIOD_NS = 5 * messages.NS_PER_S  # rig.yaml's control period
STEPS_PER_ORBIT = 1086  # about: the 300 km orbit over 5 s
TIMEOUT_S = 60.0  # a wait of a run on a loaded machine (the loop runs at ~100-500 steps/s)
RUN_END_S = 180.0  # the whole run


@pytest.fixture
def node() -> Iterator[Callable[..., Any]]:
    """``node(cls, *ros_args)``: a rig node in this process (no spinning: the parameter
    sets are made directly), its change records collected in ``node.records``."""
    made = []

    def make(cls, *ros_args: str):
        rclpy.init(args=['--ros-args', *ros_args] if ros_args else [])
        built = cls()
        made.append(built)
        built.records = []
        if hasattr(built, 'change_pub'):
            built.change_pub.publish = lambda msg: built.records.append(json.loads(msg.data))
        return built
    try:
        yield make
    finally:
        for built in made:
            if isinstance(built, Recorder):
                built.close()
            built.destroy_node()
        rclpy.try_shutdown()


def set_one(node, name: str, value):
    return node.set_parameters_atomically([Parameter(name, value=value)])


@pytest.mark.parametrize('name, value, why', [
    ('time_scale', 2.0, 'time_scale = 2.0: set at start-up only (the rig\'s clock'),
    ('mode', 'realtime', 'mode = \'realtime\': set at start-up only (the rig\'s clock'),
    ('stop_after_steps', 0, 'stop_after_steps = 0: must be above the current step 0'),
    ('control_period', 2.0, 'restart the plant to change control_period'),
])
def test_the_plant_refuses_what_splits_the_clock_or_cannot_apply(node, name, value, why):
    plant = node(PlantNode, '-p', 'stop_after_steps:=100')
    before = plant.config
    result = set_one(plant, name, value)
    assert not result.successful
    assert why in result.reason, result.reason
    assert plant.config is before and plant.records == []


def test_the_plant_records_a_change_from_its_current_step(node):
    plant = node(PlantNode, '-p', 'pairing_token:=run-t')
    assert set_one(plant, 'command_timeout', 1e-9).successful
    assert plant.hold.timeout_ns == 1  # in force from the step out of the current state
    (record,) = plant.records
    assert {k: record[k] for k in ('node', 'name', 'old', 'value', 'stamp_ns', 'step')} == {
        'node': PLANT_NODE, 'name': 'command_timeout', 'old': 30.0, 'value': 1e-9,
        'stamp_ns': 0, 'step': 0}
    assert changes.parse(json.dumps(record), 'run-t')[0] == record  # sealed by the run


def plant_state(stamp_ns: int, token: str):
    """A state as the plant paired by ``token`` publishes it (sealed: the controller
    answers no other)."""
    msg = messages.state_to_msg((0.1, 0.0, 0.0, 0.0, 20_000.0, 0.0), stamp_ns, 0.0)
    messages.seal_state(msg, token, messages.STATE_TOPIC)
    return msg


def test_the_controller_records_a_change_with_the_first_state_it_answers(node):
    controller = node(ControllerNode, '--params-file', str(RIG_PARAMS),
                      '-p', 'pairing_token:=run-t')
    assert not set_one(controller, 'time_scale', 2.0).successful
    assert set_one(controller, 'decay_per_orbit', 80.0).successful
    assert controller.records == []  # no state answered under it yet
    controller.on_state(plant_state(3 * PERIOD_NS, 'run-t'))
    (record,) = controller.records
    assert (record['name'], record['old'], record['value']) == ('decay_per_orbit', 40.0, 80.0)
    assert record['stamp_ns'] == 3 * PERIOD_NS and record['step'] is None
    assert record['law']['predicted_decay_per_orbit'] == pytest.approx(80.0)
    controller.on_state(plant_state(4 * PERIOD_NS, 'run-t'))
    assert len(controller.records) == 1  # recorded once


@pytest.mark.parametrize('cls, name, value', [(PlantNode, 'command_timeout', 10.0),
                                              (ControllerNode, 'decay_per_orbit', 80.0)])
def test_a_frozen_node_refuses_every_change(node, cls, name, value):
    frozen = node(cls, '-p', 'freeze_parameters:=true')
    result = set_one(frozen, name, value)
    assert not result.successful
    assert result.reason == changes.FROZEN_REASON
    assert frozen.records == []


def test_the_recorder_refuses_run_time_changes(node, tmp_path):
    recorder = node(Recorder, '-p', f'bag_path:={tmp_path / "bag"}')
    result = set_one(recorder, 'overwrite', True)
    assert not result.successful
    assert 'restart the recorder to change overwrite' in result.reason


def test_run_freeze_parameters_sets_it_on_every_node(tmp_path):
    from tether_hil.rig import run
    frozen = run.node_overrides(tmp_path / 'b', 10, freeze_parameters=True)
    assert all(values['freeze_parameters'] is True for values in frozen.values())
    assert all('freeze_parameters' not in values
               for values in run.node_overrides(tmp_path / 'b', 10).values())


# --- live runs over DDS ---------------------------------------------------------------

def live_run(driver, start_node, path, bag_dir, change: tuple[str, str, Any], at_step: int,
             ) -> tuple[Any, int]:
    """Plant, controller and recorder as processes on ``path`` (the plant waits for them
    and this process's subscription); once the plant is past
    ``at_step``, ``change`` (node, name, value) is set over the node's set_parameters
    service, from this process. Returns (the run record, the plant's exit status)."""
    stamps: list[int] = []
    driver.subscribe(messages.STATE_TOPIC,
                     lambda m: stamps.append(messages.stamp_to_ns(m.header.stamp)))
    recorder = start_node('recorder', path, '-p', f'bag_path:={bag_dir}',
                          '-p', 'use_sim_time:=true')
    start_node('controller', path)
    plant = start_node('plant', path)
    driver.spin_until(lambda: stamps and max(stamps) >= at_step * PERIOD_NS
                      or not plant.running(), TIMEOUT_S, f'the plant past step {at_step}')
    assert plant.running(), plant.output()
    node_name, name, value = change
    (result,) = driver.set_parameters(node_name, [Parameter(name, value=value)])
    assert result.successful, result.reason
    code = plant.wait(RUN_END_S)
    assert recorder.stop() == 0, recorder.output()
    return load_run(bag_dir), code


def bag_cli(capsys, *args: str) -> tuple[int, str]:
    capsys.readouterr()
    code = main(['bag', *args])
    return code, capsys.readouterr().out


def test_a_live_tuning_of_the_controller_is_recorded_and_passes_bag_check(
        driver, start_node, params_file, tmp_path, capsys):
    """decay_per_orbit 40 -> 80 on the running controller (lockstep, 6 orbits, set after
    the first): the change is in the bag with its step, the controller replay uses the law
    of 80 from there, and the decay after it (at least 3 orbits) is held to 80."""
    steps = 6 * STEPS_PER_ORBIT
    path = params_file(plant={'stop_after_steps': steps, 'wait_for_subscribers': 3})
    bag_dir = tmp_path / 'bag'
    run, code = live_run(driver, start_node, path, bag_dir,
                         (CONTROLLER_NODE, 'decay_per_orbit', 80.0), STEPS_PER_ORBIT)
    assert code == 0
    (change,) = run.parameter_changes
    step = change['stamp_ns'] // PERIOD_NS
    assert (change['name'], change['old'], change['value']) == ('decay_per_orbit', 40.0, 80.0)
    assert STEPS_PER_ORBIT <= step < 3 * STEPS_PER_ORBIT, step  # (the call takes a while)
    found = {f.check: f for f in check_run(run)}
    assert all(f.ok for f in found.values()), [f.line() for f in found.values()]
    assert 'and the 1 law(s) of its parameter changes' in found['controller replay'].detail
    decay = found['decay'].detail
    assert f'steps {step}..end (centre_manifold, predicted 80): PASS fitted' in decay, decay
    without = {f.check: f for f in check_run(replace(run, parameter_changes=()))}
    assert not without['controller replay'].ok  # the commands follow the recorded change

    code, out = bag_cli(capsys, 'check', str(bag_dir))
    assert code == 0, out
    assert 'PASS parameter changes: 1 replayed at their steps' in out
    code, out = bag_cli(capsys, 'info', '--json', str(bag_dir))
    listed = json.loads(out)['parameter_changes']
    assert [(c['node'], c['name'], c['value'], c['step']) for c in listed] == [
        (CONTROLLER_NODE, 'decay_per_orbit', 80.0, step)]
    code, out = bag_cli(capsys, 'info', str(bag_dir))
    assert 'parameter changes at run time' in out and 'decay_per_orbit' in out


def test_a_tiny_command_timeout_set_in_a_realtime_run_is_recorded_and_replayed(
        driver, start_node, params_file, tmp_path):
    """command_timeout 30 -> 1e-9 s on the running realtime plant: every step whose answer
    came late runs fail-safe. With the change recorded the check explains each of them
    from its step; without it (what the bag kept before: command_timeout 30) the same
    fail-safe steps fail the check, where they used to pass."""
    steps = 400
    path = params_file(shared={'mode': 'realtime', 'time_scale': 200.0},
                       plant={'stop_after_steps': steps, 'wait_for_subscribers': 3})
    run, code = live_run(driver, start_node, path, tmp_path / 'bag',
                         (PLANT_NODE, 'command_timeout', 1e-9), 100)
    assert code == 0
    (change,) = run.parameter_changes
    step = change['step']
    assert change['stamp_ns'] == step * PERIOD_NS and 100 <= step < steps
    found = {f.check: f for f in check_run(run)}
    assert all(f.ok for f in found.values()), [f.line() for f in found.values()]
    assert f'command_timeout 30.0 -> 1e-09 from step {step}' in found['parameter changes'].detail
    fail_safe = int(np.count_nonzero(run.applied_stamps[step + 1:] == NO_COMMAND))
    unrecorded = {f.check: f for f in check_run(replace(run, parameter_changes=()))}
    if fail_safe:  # (a machine so idle that every answer came in time has none)
        assert found['tensions explained'].status == 'WARN'
        assert 'shorter than one plant step' in found['tensions explained'].detail
        assert not unrecorded['tensions explained'].ok
        assert 'within the command_timeout 30 s in force' in \
            unrecorded['tensions explained'].detail
    print(f'{fail_safe} fail-safe steps after command_timeout 1e-9 from step {step}',
          file=sys.stderr)
