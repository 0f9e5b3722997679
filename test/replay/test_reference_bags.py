"""The committed reference bags: today's code must reproduce them exactly.

Regenerate (after an intended change of behaviour) with the commands in bags/README.md.
"""
import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tether_hil import bag
from tether_hil.analysis.replay.checks import check_run
from tether_hil.analysis.replay.record import load_run
from tether_hil.cli import main
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE

BAGS = Path(__file__).resolve().parents[2] / 'bags'
REFERENCE = sorted(p.parent for p in BAGS.glob('*/metadata.yaml'))


def test_there_are_reference_bags():
    assert {p.name for p in REFERENCE} >= {'centre_manifold', 'linear'}


@pytest.mark.parametrize('directory', REFERENCE, ids=lambda p: p.name)
def test_reference_bag_replays_bit_for_bit(directory):
    findings = check_run(load_run(directory))
    assert [f.line() for f in findings if not f.ok] == []
    names = {f.check for f in findings}
    assert {'continuity', 'controller replay', 'plant replay', 'tension limits'} <= names


@pytest.mark.parametrize('directory', REFERENCE, ids=lambda p: p.name)
def test_reference_bag_reads_with_rosbags(directory):
    store = get_typestore(Stores.ROS2_JAZZY)
    run = load_run(directory)
    with Reader(directory) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types['/tether/state'] == 'sensor_msgs/msg/JointState'
        states = [store.deserialize_cdr(raw, c.msgtype) for c, _, raw in
                  reader.messages([c for c in reader.connections if c.topic == '/tether/state'])]
    assert len(states) == run.states.shape[0]
    last = states[-1]
    assert list(last.name) == ['phi', 'theta', 'length']
    assert np.array_equal([last.position[0], last.velocity[0]], run.states[-1, :2])
    assert last.header.stamp.sec * 10**9 + last.header.stamp.nanosec == run.state_stamps_ns[-1]


def check_cli(capsys, directory):
    code = main(['bag', 'check', str(directory)])
    out, err = capsys.readouterr()
    return code, out, err


def test_clean_copy_passes(rewrite, tmp_path, capsys):
    copy = rewrite(BAGS / 'centre_manifold', tmp_path / 'copy')
    code, out, _ = check_cli(capsys, copy)
    assert code == 0 and ' 0 failed' in out


@pytest.mark.parametrize('resealed', [True, False])
def test_changed_command_fails(rewrite, tmp_path, capsys, resealed):
    """One command changed by 1e-12: sealed again with the recorded token (by a forger who
    read it), the controller replay finds it; left as it is, its seal no longer holds."""
    from tether_hil.bag import read_bag
    from tether_hil.present.trajectory_bag import OFFLINE_INSTANCE
    from tether_rig import messages, pairing

    token = read_bag(BAGS / 'centre_manifold').parameters['tether_plant']['pairing_token']

    def edit(i, m):
        if m.topic == '/tether/tension_command' and m.log_time_ns == 500 * 5 * 10**9:
            stamp, tension = messages.msg_to_command(messages.deserialize(m.data, m.topic))
            tension *= 1 + 1e-12
            seal = pairing.seal(token, OFFLINE_INSTANCE, stamp, tension) if resealed else ''
            return m._replace(data=messages.serialize(messages.command_to_msg(tension, stamp,
                                                                              seal)))
        return m
    code, out, _ = check_cli(capsys, rewrite(BAGS / 'centre_manifold', tmp_path / 't', edit))
    assert code == 1
    if resealed:
        assert 'FAIL controller replay: 1 of 5431 commands differ' in out
        assert 'first at 2500000000000 ns' in out
    else:
        assert 'FAIL command integrity: 1 recorded command(s) not sealed' in out
        assert 'FAIL tensions explained' in out


def test_removed_step_fails_continuity(rewrite, tmp_path, capsys):
    def edit(i, m):
        return None if m.log_time_ns == 100 * 5 * 10**9 else m
    code, out, _ = check_cli(capsys, rewrite(BAGS / 'centre_manifold', tmp_path / 't', edit))
    assert code == 1
    assert 'FAIL continuity: 1 gap(s) in the state stamps; first at state 99' in out
    assert '(missing)' in out


def test_wrong_parameters_fail_the_replays(rewrite, tmp_path, capsys):
    def edit(metadata):
        params = {k: json.loads(v) for k, v in metadata[bag.PARAMETERS_RECORD].items()}
        for node in (PLANT_NODE, CONTROLLER_NODE):
            params[node]['subsatellite_mass'] = 510.0
        return dict(metadata, **{bag.PARAMETERS_RECORD: bag.parameters_metadata(params)})
    code, out, _ = check_cli(capsys, rewrite(BAGS / 'centre_manifold', tmp_path / 't',
                                             edit_metadata=edit))
    assert code == 1
    assert 'FAIL controller replay' in out and 'FAIL plant replay' in out


def test_truncated_bag_is_refused_with_a_hint(tmp_path, capsys):
    copy = tmp_path / 'cut'
    shutil.copytree(BAGS / 'centre_manifold', copy)
    mcap = next(copy.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    code, out, err = check_cli(capsys, copy)
    assert code == 1 and out == ''  # damaged: exit 1, one line
    assert len(err.splitlines()) == 1
    assert 'truncated' in err and 'tether-hil bag recover' in err


def test_not_a_bag_is_refused(tmp_path, capsys):
    (tmp_path / 'notes.txt').write_text('hello')
    code, _, err = check_cli(capsys, tmp_path)
    assert code == 2 and err.startswith('tether-hil: error: ')
    code, _, err = check_cli(capsys, tmp_path / 'notes.txt')
    assert code == 2


def test_check_findings_are_dataclasses_with_lines():
    finding = check_run(load_run(BAGS / 'linear'))[0]
    assert dataclasses.is_dataclass(finding)
    assert finding.line().startswith('PASS ')


def nested_definitions_stripped(definition: str) -> str:
    """The top-level message alone: what a schema without its nested definitions holds."""
    return definition.split('\n' + '=' * 80 + '\n')[0]


def schema_types(definition: str, type_name: str) -> dict:
    """Every type a ros2msg schema defines, parsed by rosbags: rosbag2 writes each .msg
    file as it is (comments, relative names), generate_msgdef a normalised text, so the
    two are compared as the types they define."""
    return get_types_from_msg(definition, type_name)


def expected_types(store, type_name: str) -> dict:
    return schema_types(store.generate_msgdef(type_name, ros_version=2)[0], type_name)


def test_schema_text_of_each_recorded_type_is_rosbags_msgdef():
    """The schema written for each rig topic (and the run-record channel) defines what
    rosbags' generate_msgdef defines for the type, nested definitions included."""
    from tether_hil.bag import topics
    from tether_rig import messages

    store = get_typestore(Stores.ROS2_JAZZY)
    specs = [topics.bag_topic(t, messages.rig_qos()) for t in messages.MESSAGE_TYPES]
    specs.append(bag.format.run_record_topic())
    for spec in specs:
        expected = expected_types(store, spec.type_name)
        assert schema_types(spec.definition, spec.type_name) == expected, spec.name
        assert all(store.fielddefs[name] == fields for name, fields in expected.items())
    state = topics.bag_topic(messages.STATE_TOPIC, messages.rig_qos())
    assert schema_types(nested_definitions_stripped(state.definition), state.type_name) != \
        expected_types(store, state.type_name)  # a schema without nested definitions fails


@pytest.mark.parametrize('directory', REFERENCE, ids=lambda p: p.name)
def test_reference_bag_schemas_are_rosbags_msgdef(directory):
    store = get_typestore(Stores.ROS2_JAZZY)
    with open(next(directory.glob('*.mcap')), 'rb') as f:
        schemas = list(make_reader(f).get_summary().schemas.values())
    assert {s.name for s in schemas} >= {'sensor_msgs/msg/JointState',
                                         'rosgraph_msgs/msg/Clock', bag.RUN_RECORD_TYPE}
    for schema in schemas:
        assert schema_types(schema.data.decode(), schema.name) == \
            expected_types(store, schema.name), schema.name
