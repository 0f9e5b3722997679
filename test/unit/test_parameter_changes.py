"""Run-time parameter changes in the record: the change records (tether_rig.changes) and
bag check replaying a run with each change in force from its step."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.integrity import check_applied
from tether_hil.analysis.replay.record import RunRecord, run_from_messages
from tether_hil.analysis.replay.timeline import Schedule, Segment, listed
from tether_hil.bag import read_bag
from tether_hil.offline.loop import simulate
from tether_hil.present.bag_info import info_text
from tether_hil.present.trajectory_bag import recorded_parameters, write_trajectory
from tether_rig import changes, messages
from tether_rig.names import CONTROLLER_NODE, NO_COMMAND, PLANT_NODE
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
STEPS = 40
PERIOD_NS = 5 * messages.NS_PER_S
TOKEN = 'run-changes-test'
CHANGES = '/' + messages.PARAMETER_CHANGES_TOPIC
LAW = derive(load_controller_config(CONFIG))
LAW_RECORD = json.loads(json.dumps(LAW.summary()))


@pytest.fixture(scope='module')
def recorded(tmp_path_factory) -> tuple[dict, list[tuple[str, bytes]]]:
    """(parameters, [(topic, bytes)]) of a short offline lockstep run sealed with TOKEN."""
    parameters = recorded_parameters(CONFIG)
    for values in parameters.values():
        values['pairing_token'] = TOKEN
    directory = tmp_path_factory.mktemp('bag') / 'run'
    write_trajectory(directory, simulate(load_plant_config(CONFIG), LAW, STEPS), LAW,
                     parameters)
    bag = read_bag(directory)
    return bag.parameters, [(m.topic, m.data) for m in bag.messages]


def change(node: str, name: str, old, value, step: int, token: str = TOKEN,
           law: dict | None = None) -> tuple[str, bytes]:
    text = changes.record(node, name, old, value, step * PERIOD_NS,
                          step if node == PLANT_NODE else None, 1_000 + step, token, law)
    return CHANGES, messages.serialize(messages.change_msg(text))


def findings(parameters, stream) -> dict:
    return {f.check: f for f in check_run(run_from_messages(parameters, stream,
                                                            law_record=LAW_RECORD))}


def test_a_run_without_changes_says_so(recorded):
    result = findings(*recorded)
    assert result['parameter changes'].ok
    assert 'none at run time' in result['parameter changes'].detail
    assert all(f.ok for f in result.values()), [f.line() for f in result.values()]


def test_commands_that_do_not_follow_a_recorded_law_change_fail_from_its_step(recorded):
    """The record says decay_per_orbit 80 from step 20, but the commands kept the law of
    40: the controller replay, using the law in force at each step, names step 20."""
    parameters, stream = recorded
    faster = derive(replace(LAW.config, decay_per_orbit=80.0))
    stream = stream + [change(CONTROLLER_NODE, 'decay_per_orbit', 40.0, 80.0, 20,
                              law=faster.summary())]
    result = findings(parameters, stream)
    assert result['parameter changes'].ok, result['parameter changes'].line()
    assert 'decay_per_orbit 40.0 -> 80.0 from step 20' in result['parameter changes'].detail
    replay = result['controller replay']
    assert not replay.ok
    assert f'{STEPS - 20} of {STEPS} commands differ' in replay.detail
    assert f'first at {20 * PERIOD_NS} ns' in replay.detail
    assert '2 spans of one law' in result['decay'].detail  # each too short: SKIP each
    assert result['decay'].status == 'SKIP'


def test_a_recorded_stop_after_steps_change_is_the_planned_length(recorded):
    """Planned 100 steps at start-up, changed to 40 at step 10: the run is as long as
    planned; without the record it is cut short."""
    parameters, stream = recorded
    planned = {**parameters, PLANT_NODE: dict(parameters[PLANT_NODE], stop_after_steps=100)}
    assert not findings(planned, stream)['planned length'].ok
    result = findings(planned, stream + [change(PLANT_NODE, 'stop_after_steps', 100, 40, 10)])
    assert result['planned length'].ok, result['planned length'].line()
    assert result['parameter changes'].ok


@pytest.mark.parametrize('node, name, old, value, step, why', [
    (PLANT_NODE, 'time_scale', 1.0, 2000.0, 5, 'time_scale = 2000.0: set at start-up only'),
    (CONTROLLER_NODE, 'mode', 'lockstep', 'realtime', 5, 'mode = \'realtime\': set at start'),
    (PLANT_NODE, 'stop_after_steps', 40, 0, 5,
     'stop_after_steps = 0: must be above the current step 5'),
    (PLANT_NODE, 'subsatellite_mass', 500.0, 600.0, 5, 'the plant takes only command_timeout'),
    (PLANT_NODE, 'command_timeout', 12.0, 1e-9, 5,
     'its old value 12.0 is not the 30.0 in force'),
])
def test_a_recorded_change_the_rig_refuses_fails_the_check(recorded, node, name, old, value,
                                                           step, why):
    parameters, stream = recorded
    result = findings(parameters, stream + [change(node, name, old, value, step)])
    assert not result['parameter changes'].ok
    assert 'the rig refuses it' in result['parameter changes'].detail
    assert why in result['parameter changes'].detail, result['parameter changes'].detail


def test_a_change_before_the_first_state_may_be_in_the_start_up_record(recorded):
    """Taken before the recorder read the parameters: the start-up record holds the new
    value already."""
    parameters, stream = recorded
    result = findings(parameters, stream + [change(PLANT_NODE, 'command_timeout', 12.0, 30.0,
                                                   0)])
    assert result['parameter changes'].ok, result['parameter changes'].line()
    result = findings(parameters, stream + [change(PLANT_NODE, 'command_timeout', 12.0, 30.0,
                                                   1)])
    assert not result['parameter changes'].ok  # later, the old value must be in force


def test_any_change_of_a_frozen_run_fails_the_check(recorded):
    parameters, stream = recorded
    frozen = {node: dict(values, freeze_parameters=True) for node, values in parameters.items()}
    result = findings(frozen, stream + [change(PLANT_NODE, 'command_timeout', 30.0, 10.0, 3)])
    assert not result['parameter changes'].ok
    assert changes.FROZEN_REASON in result['parameter changes'].detail


def test_a_change_record_not_sealed_by_the_run_fails_the_check(recorded):
    parameters, stream = recorded
    result = findings(parameters, stream + [
        change(PLANT_NODE, 'command_timeout', 30.0, 10.0, 3, token='run-other')])
    assert not result['parameter changes'].ok
    assert '1 record(s) on tether/parameter_changes not from the rig\'s nodes' in \
        result['parameter changes'].detail
    assert 'not sealed' in result['parameter changes'].detail


def realtime_run(applied: list[int]) -> RunRecord:
    """A realtime record of len(applied) steps: step k requested the command it names
    (``applied[k]``: a state's stamp) or, NO_COMMAND, the nominal tension."""
    nominal = -load_plant_config(CONFIG).system.nominal_tension_magnitude()
    n = len(applied) + 1
    stamps = np.arange(n, dtype=np.int64) * PERIOD_NS
    commands = -np.linspace(30.0, 40.0, n)  # one command answering each state
    requested = [0.0] + [nominal if s == NO_COMMAND else float(commands[s // PERIOD_NS])
                         for s in applied]
    return RunRecord({}, stamps, np.zeros((n, 6)), np.zeros(n), stamps, commands,
                     requested=np.array(requested),
                     applied_stamps=np.array([NO_COMMAND] + applied, dtype=np.int64))


def timeouts(*segments: tuple[int, float]) -> Schedule:
    """A schedule with ``command_timeout`` [s] from each (step, value)."""
    plant = replace(load_plant_config(CONFIG), mode='realtime')
    return Schedule(tuple(Segment(step * PERIOD_NS, replace(plant, command_timeout=t), LAW)
                          for step, t in segments))


def test_a_fail_safe_step_with_a_command_within_the_timeout_fails():
    """The plant applied the command of state 3 over step 3, then ran fail-safe over step
    4: a command 5 s old is within command_timeout 30 s, so the plant, which keeps the
    newest command it accepted, had one (the issue's unrecorded command_timeout 1e-9)."""
    nominal = -load_plant_config(CONFIG).system.nominal_tension_magnitude()
    run = realtime_run([0, PERIOD_NS, 2 * PERIOD_NS, 3 * PERIOD_NS, NO_COMMAND])
    finding = check_applied(run, nominal, timeouts((0, 30.0)))
    assert not finding.ok
    assert 'first over step 4 (t = 20 s)' in finding.detail
    assert 'within the command_timeout 30 s in force' in finding.detail
    # the same steps under command_timeout 1e-9 from step 4: the fail-safe is due
    finding = check_applied(run, nominal, timeouts((0, 30.0), (4, 1e-9)))
    assert finding.ok, finding.line()
    assert '1 under the nominal tension' in finding.detail
    assert finding.status == 'WARN'  # a timeout below one step refuses every late answer
    assert '1 of them fail-safe under a command_timeout (1e-09 s at step 4) shorter than one ' \
        'plant step (5 s)' in finding.detail


def test_a_fail_safe_step_after_the_timeout_passes():
    """No command after state 0: fail-safe once it is older than 10 s (steps 3, 4)."""
    nominal = -load_plant_config(CONFIG).system.nominal_tension_magnitude()
    run = realtime_run([0, 0, 0, NO_COMMAND, NO_COMMAND])
    assert check_applied(run, nominal, timeouts((0, 10.0))).status == 'PASS'
    assert not check_applied(run, nominal, timeouts((0, 15.0))).ok  # step 3: 15 s old


@pytest.mark.parametrize('name, old, new, frozen, reason', [
    ('decay_per_orbit', 40.0, 80.0, True, changes.FROZEN_REASON),
    ('mode', 'lockstep', 'realtime', False, 'mode = \'realtime\': set at start-up only'),
    ('time_scale', 1.0, 2.0, False, 'time_scale = 2.0: set at start-up only'),
    ('pairing_token', 'a', 'b', False, 'set at start-up only'),
    ('decay_per_orbit', 40.0, 80.0, False, None),
    ('mode', 'realtime', 'realtime', False, None),
])
def test_the_rules_every_node_holds_a_change_to(name, old, new, frozen, reason):
    got = changes.refusal(name, old, new, frozen)
    assert got == reason if reason is None else reason in got


@pytest.mark.parametrize('steps, step, refused', [(0, 0, True), (0, 10, True),
                                                  (10, 10, True), (11, 10, False)])
def test_stop_after_steps_must_lie_ahead(steps, step, refused):
    reason = changes.stop_refusal(steps, step)
    assert (reason is not None) == refused
    if refused:
        assert f'stop_after_steps = {steps}' in reason and f'current step {step}' in reason


def test_a_record_round_trips_and_a_tampered_one_is_refused():
    text = changes.record(PLANT_NODE, 'command_timeout', 30.0, 1e-9, 25 * PERIOD_NS, 25, 7,
                          TOKEN)
    body, why = changes.parse(text, TOKEN)
    assert why == '' and body['value'] == 1e-9 and body['step'] == 25
    tampered = json.dumps(dict(json.loads(text), value=30.0))
    assert changes.parse(tampered, TOKEN) == (None, 'not sealed by the rig\'s node '
                                              '(pairing_token)')
    assert changes.parse('{"node": 1}', TOKEN)[0] is None
    assert changes.parse('not json', TOKEN) == (None, 'not JSON')


def test_bag_info_lists_the_changes_with_their_steps():
    body, _ = changes.parse(changes.record(CONTROLLER_NODE, 'decay_per_orbit', 40.0, 80.0,
                                           300 * PERIOD_NS, None, 9, TOKEN), TOKEN)
    rows = listed([body], PERIOD_NS)
    assert rows == [{'node': CONTROLLER_NODE, 'name': 'decay_per_orbit', 'old': 40.0,
                     'value': 80.0, 'step': 300, 'stamp_ns': 300 * PERIOD_NS, 'wall_ns': 9}]
    text = info_text({'path': 'b', 'topics': {}, 'parameter_changes': rows}, {})
    assert 'parameter changes at run time' in text
    assert 'tether_controller  decay_per_orbit  40   80   300' in text
    assert 'none' in info_text({'path': 'b', 'topics': {}, 'parameter_changes': []}, {})
