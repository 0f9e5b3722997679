"""bag check's command integrity: foreign commands and unexplained tensions fail it."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import run_from_messages
from tether_hil.bag import read_bag
from tether_hil.offline.loop import simulate
from tether_hil.present.trajectory_bag import recorded_parameters, write_trajectory
from tether_hil.rig import run
from tether_rig import messages, pairing
from tether_rig.names import PLANT_NODE
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
STEPS = 40
TOKEN = 'run-unit-test'
COMMAND = '/' + messages.COMMAND_TOPIC
TRUE = '/' + messages.STATE_TRUE_TOPIC
LAW_RECORD = json.loads(json.dumps(derive(load_controller_config(CONFIG)).summary()))


@pytest.fixture(scope='module')
def recorded(tmp_path_factory) -> tuple[dict, list[tuple[str, bytes]]]:
    """(parameters, [(topic, bytes)]) of a short offline run sealed with ``TOKEN``."""
    parameters = recorded_parameters(CONFIG)
    for values in parameters.values():
        values['pairing_token'] = TOKEN
    law = derive(load_controller_config(CONFIG))
    traj = simulate(load_plant_config(CONFIG), law, STEPS)
    directory = tmp_path_factory.mktemp('bag') / 'run'
    write_trajectory(directory, traj, law, parameters)
    return parameters, [(m.topic, m.data) for m in read_bag(directory).messages]


def resealed(msg, topic: str) -> bytes:
    """``msg`` edited, sealed again with ``TOKEN`` (as the plant seals what it publishes)."""
    msg.header.frame_id = pairing.state_body(msg.header.frame_id)
    messages.seal_state(msg, TOKEN, topic)
    return messages.serialize(msg)


def findings(parameters, stream) -> dict[str, object]:
    return {f.check: f for f in check_run(run_from_messages(parameters, stream,
                                                            law_record=LAW_RECORD))}


def test_an_offline_run_is_sealed_and_explained(recorded):
    result = findings(*recorded)
    assert result['command integrity'].ok, result['command integrity'].line()
    assert f'{STEPS} commands, all sealed' in result['command integrity'].detail
    assert result['tensions explained'].ok, result['tensions explained'].line()
    assert all(f.ok for f in result.values()), [f.line() for f in result.values()]


@pytest.mark.parametrize('tension', [-1e6, math.nan])
def test_recorded_foreign_commands_fail_the_check(recorded, tension):
    """A rogue answering each state (-1e6 N, or NaN): its commands are recorded, refused
    by the plant (the trajectory is untouched) and named by bag check."""
    parameters, stream = recorded
    rogue = []
    for topic, data in stream:
        rogue.append((topic, data))
        if topic == COMMAND:
            stamp = messages.stamp_to_ns(messages.deserialize(data, topic).header.stamp)
            msg = messages.command_to_msg(-1.0, stamp)
            msg.effort = [tension]
            rogue.append((COMMAND, messages.serialize(msg)))
    result = findings(parameters, rogue)
    assert not result['command integrity'].ok
    assert f'{STEPS} recorded command(s) not sealed' in result['command integrity'].detail
    # kept out of the other checks: the controller's commands still replay bit for bit
    assert result['controller replay'].ok and result['commands'].ok
    assert result['tensions explained'].ok


def test_a_tension_no_command_explains_fails_at_its_step(recorded):
    """The plant requested -1e6 N over step 7 (as a plant that obeyed a rogue would)."""
    parameters, stream = recorded
    forged = []
    for topic, data in stream:
        if topic == TRUE:
            msg = messages.deserialize(data, topic)
            if messages.stamp_to_ns(msg.header.stamp) == 8 * 5 * messages.NS_PER_S:
                msg.effort = [0.0, -1e6, msg.effort[2]]
                data = resealed(msg, topic)
        forged.append((topic, data))
    finding = findings(parameters, forged)['tensions explained']
    assert not finding.ok
    assert '1 requested tension(s)' in finding.detail
    assert 'first over step 7 (t = 35 s): requested -1000000.0 N' in finding.detail


def test_a_command_sealed_with_another_token_is_foreign(recorded):
    parameters, stream = recorded
    other = {node: dict(values, pairing_token='run-other') for node, values in
             parameters.items()}
    result = findings(other, stream)
    assert not result['command integrity'].ok
    assert not result['tensions explained'].ok  # no sealed command explains the tensions


def test_a_bag_without_a_token_is_not_checked_and_says_so(recorded):
    parameters, stream = recorded
    legacy = {node: {k: v for k, v in values.items() if k != 'pairing_token'}
              for node, values in parameters.items()}
    assert 'pairing_token' not in legacy[PLANT_NODE]
    result = findings(legacy, stream)
    assert result['command integrity'].ok
    assert result['command integrity'].detail.startswith('not checked')
    assert result['tensions explained'].ok  # every recorded command counts: explained


@pytest.mark.parametrize('finished, passed, foreign, status', [
    (True, True, 0, 0), (True, False, 0, 1), (True, True, 3, run.EXIT_FOREIGN),
    (True, False, 3, run.EXIT_FOREIGN), (False, True, 3, 3), (False, False, 0, 3)])
def test_run_exit_status(finished, passed, foreign, status):
    assert run.EXIT_FOREIGN == 4
    assert run.exit_status(finished, passed, foreign) == status


def test_a_command_for_a_forged_state_is_named_with_plain_numbers(recorded):
    """A state the controller's command does not answer (sealed again, as whoever holds
    the bag's token can): the controller replay names the recorded and the recomputed
    tension as numbers, not as numpy reprs."""
    parameters, stream = recorded
    measured = '/' + messages.STATE_TOPIC
    forged = []
    for topic, data in stream:
        if topic == measured:
            msg = messages.deserialize(data, topic)
            if messages.stamp_to_ns(msg.header.stamp) == 3 * 5 * messages.NS_PER_S:
                msg.position = [msg.position[0] + 0.01] + list(msg.position[1:])  # not clamped
                data = resealed(msg, topic)
        forged.append((topic, data))
    finding = findings(parameters, forged)['controller replay']
    assert not finding.ok
    assert 'first at 15000000000 ns: recorded -' in finding.detail
    assert 'np.' not in finding.detail and 'law gives -' in finding.detail, finding.detail


def with_rogue_states(stream, topic: str, stamp_ahead: int) -> list[tuple[str, bytes]]:
    """``stream`` with an unsealed state on ``topic`` before each recorded one: the next
    state's values, stamped ``stamp_ahead`` steps ahead, its effort a rogue tension."""
    out = []
    for recorded_topic, data in stream:
        if recorded_topic == topic:
            msg = messages.deserialize(data, topic)
            msg.header.stamp = messages.ns_to_stamp(
                messages.stamp_to_ns(msg.header.stamp) + stamp_ahead * 5 * messages.NS_PER_S)
            msg.header.frame_id = ''
            msg.effort = [0.0, -1e6, -1e6]
            out.append((topic, messages.serialize(msg)))
        out.append((recorded_topic, data))
    return out


@pytest.mark.parametrize('topic', ['/' + messages.STATE_TOPIC, TRUE])
def test_states_the_plant_did_not_seal_fail_state_integrity_only(recorded, topic):
    """A rogue on a state topic: its states are named (topic, count) and never used as the
    plant's, so no other check blames the plant (a fake tether/state_true stamped ahead
    used to take the true state's slot)."""
    result = findings(recorded[0], with_rogue_states(recorded[1], topic, 1))
    finding = result['state integrity']
    assert not finding.ok
    assert f'{STEPS + 1} recorded state(s) not sealed by the plant' in finding.detail
    assert f'{STEPS + 1} on {topic}' in finding.detail
    assert [f.check for f in result.values() if not f.ok] == ['state integrity']


def test_a_bag_whose_states_carry_no_seal_is_checked_as_before_and_says_so(recorded):
    """A bag from before the state seal: every state is the plant's, state integrity SKIP."""
    parameters, stream = recorded
    unsealed = []
    for topic, data in stream:
        if topic in ('/' + messages.STATE_TOPIC, TRUE):
            msg = messages.deserialize(data, topic)
            msg.header.frame_id = ''
            data = messages.serialize(msg)
        unsealed.append((topic, data))
    result = findings(parameters, unsealed)
    assert result['state integrity'].status == 'SKIP'
    assert 'recorded before states were sealed' in result['state integrity'].detail
    assert all(f.ok for f in result.values()), [f.line() for f in result.values()]
    sealed = findings(*recorded)['state integrity']
    assert sealed.ok and f'{STEPS + 1} states, all sealed by the plant' in sealed.detail
