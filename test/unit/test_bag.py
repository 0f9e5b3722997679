"""tether_hil.bag against independent readers (rosbags, mcap), its refusals and recovery.

No rclpy: the CDR comes from rosbags' serializer.
"""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import Writer
from rosbags.rosbag2 import Reader
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_typestore

import tether_hil
from tether_hil import bag
from tether_rig.errors import DamagedBagError

BOUND = 3  # bound copies of the version, parameters and law records in a sample bag
TS = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
CLOCK = 'rosgraph_msgs/msg/Clock'
ROOT = Path(__file__).resolve().parents[2]
RELIABLE = bag.qos_yaml([bag.QosProfile('reliable', 'volatile', 'keep_last', 10)])
BEST_EFFORT = bag.qos_yaml([bag.QosProfile('best_effort', 'volatile', 'keep_last', 1)])
PARAMETERS = {'tether_plant': {'mode': 'lockstep', 'initial_offset': [0.1, 0, 0, 0, 0, 0]},
              'tether_controller': {'decay_per_orbit': 40.0, 'k1': None}}
LAW = {'law': 'centre_manifold', 'a1': 1.9e-3, 'k': [1.0, 2.0, 3.0, 4.0],
       'eta': {'xi1': {'phi^2': 0.5}}}


def spec(name: str, type_name: str, qos: str = RELIABLE) -> bag.TopicSpec:
    return bag.TopicSpec(name, type_name, TS.generate_msgdef(type_name, ros_version=2)[0],
                         qos, TS.hash_rihs01(type_name))


TOPICS = [spec('/tether/state', JOINT_STATE), spec('/tether/tension_command', JOINT_STATE),
          spec('/clock', CLOCK, BEST_EFFORT)]


def state_cdr(k: int) -> bytes:
    msg = TS.types[JOINT_STATE](
        header=TS.types['std_msgs/msg/Header'](
            stamp=TS.types['builtin_interfaces/msg/Time'](sec=5 * k, nanosec=k), frame_id=''),
        name=['phi', 'theta', 'length'], position=np.array([0.01 * k, 0.0, 20_000.0 + k]),
        velocity=np.array([1e-4, 0.0, 0.0]), effort=np.array([0.0, 0.0, -40.0 - k]))
    return bytes(TS.serialize_cdr(msg, JOINT_STATE))


def command_cdr(k: int) -> bytes:
    msg = TS.types[JOINT_STATE](
        header=TS.types['std_msgs/msg/Header'](
            stamp=TS.types['builtin_interfaces/msg/Time'](sec=5 * k, nanosec=0), frame_id=''),
        name=['length'], position=np.array([]), velocity=np.array([]),
        effort=np.array([-41.0 - k]))
    return bytes(TS.serialize_cdr(msg, JOINT_STATE))


def clock_cdr(k: int) -> bytes:
    msg = TS.types[CLOCK](clock=TS.types['builtin_interfaces/msg/Time'](sec=5 * k, nanosec=0))
    return bytes(TS.serialize_cdr(msg, CLOCK))


def write_sample(directory: Path, n: int = 50, **kwargs) -> Path:
    """n states, n commands, n clocks; log time k ms + 1 s, publish time 10 us earlier."""
    metadata = {bag.PARAMETERS_RECORD: bag.parameters_metadata(PARAMETERS),
                bag.LAW_RECORD: bag.law_metadata(LAW)}
    with bag.BagWriter(directory, TOPICS, metadata=metadata, **kwargs) as writer:
        for k in range(n):
            t = 1_000_000_000 + k * 1_000_000
            writer.write('/tether/state', state_cdr(k), t, t - 10_000)
            writer.write('/tether/tension_command', command_cdr(k), t + 1, t - 9_000)
            writer.write('/clock', clock_cdr(k), t + 2)
    return directory


@pytest.fixture
def sample(tmp_path: Path) -> Path:
    return write_sample(tmp_path / 'sample')


def test_version_matches_package_xml_and_setup_py():
    xml = (ROOT / 'package.xml').read_text()
    assert re.search(r'<version>([^<]+)</version>', xml).group(1) == tether_hil.__version__
    setup = (ROOT / 'setup.py').read_text()
    assert re.search(r"version='([^']+)'", setup).group(1) == tether_hil.__version__


def test_layout_is_rosbag2s(sample):
    assert sorted(p.name for p in sample.iterdir()) == ['metadata.yaml', 'sample_0.mcap']


def test_our_reader_round_trip(sample):
    b = bag.read_bag(sample)
    assert {t.name: (t.type_name, t.message_count) for t in b.topics.values()} == {
        '/tether/state': (JOINT_STATE, 50), '/tether/tension_command': (JOINT_STATE, 50),
        '/clock': (CLOCK, 50)}
    assert len(b.messages) == 150
    assert [m.log_time_ns for m in b.messages] == sorted(m.log_time_ns for m in b.messages)
    states = b.on('/tether/state')
    assert [m.log_time_ns for m in states] == [1_000_000_000 + k * 1_000_000 for k in range(50)]
    assert [m.publish_time_ns for m in states] == [m.log_time_ns - 10_000 for m in states]
    assert b.on('/clock')[3].publish_time_ns == b.on('/clock')[3].log_time_ns  # defaulted
    assert [m.data for m in states] == [state_cdr(k) for k in range(50)]
    msg = TS.deserialize_cdr(states[7].data, JOINT_STATE)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (35, 7)
    assert list(msg.position) == [0.07, 0.0, 20_007.0]
    assert b.start_ns == 1_000_000_000 and b.end_ns == 1_000_000_000 + 49_000_000 + 2
    assert b.version == tether_hil.__version__
    assert b.parameters == PARAMETERS
    assert b.law == LAW
    assert b.topics['/tether/state'].type_hash == TS.hash_rihs01(JOINT_STATE)
    with pytest.raises(ValueError, match='no topic /diagnostics'):
        b.on('/diagnostics')


def test_rosbags_reads_it(sample):
    with Reader(sample) as reader:
        assert reader.message_count == 150 + BOUND  # and the bound copies of the records
        assert reader.duration == 49_000_000 + 2 + 1  # rosbags counts the end inclusively
        conns = {c.topic: c for c in reader.connections}
        assert {t: (c.msgtype, c.msgcount) for t, c in conns.items()} == {
            '/tether/state': (JOINT_STATE, 50), '/tether/tension_command': (JOINT_STATE, 50),
            '/clock': (CLOCK, 50), bag.RUN_RECORD_TOPIC: (bag.RUN_RECORD_TYPE, BOUND)}
        assert conns['/tether/state'].digest == TS.hash_rihs01(JOINT_STATE)
        assert 'float64[] position' in conns['/tether/state'].msgdef.data
        qos = conns['/clock'].ext.offered_qos_profiles[0]
        assert (qos.reliability.name, qos.depth) == ('BEST_EFFORT', 1)
        rows = [(c.topic, t, TS.deserialize_cdr(raw, c.msgtype))
                for c, t, raw in reader.messages()]
    assert len(rows) == 150 + BOUND
    bound = [json.loads(m.data) for topic, _, m in rows if topic == bag.RUN_RECORD_TOPIC]
    assert {b['record']: b['metadata'] for b in bound}[bag.PARAMETERS_RECORD] == \
        bag.parameters_metadata(PARAMETERS)
    commands = [m for topic, _, m in rows if topic == '/tether/tension_command']
    assert [m.effort[0] for m in commands] == [-41.0 - k for k in range(50)]
    clocks = [m.clock.sec for topic, _, m in rows if topic == '/clock']
    assert clocks == [5 * k for k in range(50)]


def test_mcap_reader_finds_summary_indexes_and_records(sample):
    with open(sample / 'sample_0.mcap', 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert (header.profile, header.library) == ('ros2', f'tether_hil {tether_hil.__version__}')
        summary = reader.get_summary()
        stats = summary.statistics
        assert stats.message_count == 150 + BOUND and stats.channel_count == 4
        assert stats.schema_count == 3  # JointState once for two topics, and String
        assert sorted(stats.channel_message_counts.values()) == [BOUND, 50, 50, 50]
        assert summary.chunk_indexes
        assert all(len(ci.message_index_offsets) == 4 for ci in summary.chunk_indexes)
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        channels = list(summary.channels.values())
        assert {c.message_encoding for c in channels} == {'cdr'}
        assert all(set(c.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
                   for c in channels)
        assert sorted(i.name for i in summary.metadata_indexes) == [
            'rosbag2', 'tether_hil.law', 'tether_hil.parameters', 'tether_hil.version']
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert records['tether_hil.version'] == {'package': 'tether_hil',
                                                 'version': tether_hil.__version__}
        messages = list(reader.iter_messages(topics=['/tether/state']))
    assert len(messages) == 50
    embedded = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    on_disk = yaml.safe_load((sample / 'metadata.yaml').read_text())
    assert embedded == on_disk['rosbag2_bagfile_information']


def test_metadata_yaml_is_rosbag2_version_9(sample):
    meta = yaml.safe_load((sample / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert (meta['storage_identifier'], meta['ros_distro']) == ('mcap', 'jazzy')
    assert meta['relative_file_paths'] == ['sample_0.mcap']
    assert meta['message_count'] == 150 + BOUND
    assert meta['files'][0]['message_count'] == 150 + BOUND
    assert meta['starting_time']['nanoseconds_since_epoch'] == 1_000_000_000
    assert meta['duration']['nanoseconds'] == 49_000_002
    topic = meta['topics_with_message_count'][0]
    assert topic['message_count'] == 50
    assert topic['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'
    from rosbags.rosbag2.metadata import parse_qos
    assert parse_qos(topic['topic_metadata']['offered_qos_profiles'])[0].depth == 10


def test_info(sample):
    summary = bag.info(sample)
    assert summary['message_count'] == 150
    assert summary['duration_s'] == pytest.approx(0.049000002)
    assert summary['topics']['/clock'] == {'type': CLOCK, 'count': 50}
    assert summary['parameters'] == PARAMETERS and summary['law'] == LAW
    assert summary['version'] == tether_hil.__version__


def test_empty_bag_reads(tmp_path):
    bag.BagWriter(tmp_path / 'e', TOPICS, metadata={}).close()
    b = bag.read_bag(tmp_path / 'e')
    assert b.messages == [] and b.start_ns is None
    assert b.parameters == {} and b.law is None
    with Reader(tmp_path / 'e') as reader:
        assert reader.message_count == 1  # the version record's bound copy


def test_refuses_non_empty_directory_unless_overwrite(sample, tmp_path):
    with pytest.raises(ValueError, match='exists and is not empty'):
        bag.BagWriter(sample, TOPICS, metadata={})
    assert len(bag.read_bag(sample).messages) == 150  # untouched
    write_sample(sample, n=3, overwrite=True)
    assert len(bag.read_bag(sample).messages) == 9
    (sample / 'notes.txt').write_text('mine')
    with pytest.raises(ValueError, match=r'not part of a bag \(notes.txt\)'):
        bag.BagWriter(sample, TOPICS, metadata={}, overwrite=True)
    assert (sample / 'notes.txt').exists()
    (tmp_path / 'file').write_text('')
    with pytest.raises(ValueError, match='not a directory'):
        bag.BagWriter(tmp_path / 'file', TOPICS, metadata={})


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(ValueError, match='fully qualified'):
        spec('tether/state', JOINT_STATE)
    with pytest.raises(ValueError, match='not pkg/msg/Name'):
        bag.TopicSpec('/x', 'JointState', 'float64 x', RELIABLE)
    with pytest.raises(ValueError, match='lacks depth'):
        bag.TopicSpec('/x', JOINT_STATE, 'float64 x', '- history: keep_last')
    with pytest.raises(ValueError, match='reliability'):
        bag.QosProfile('sometimes', 'volatile', 'keep_last', 1)
    with pytest.raises(ValueError, match='given twice'):
        bag.BagWriter(tmp_path / 'a', TOPICS + TOPICS[:1], metadata={})
    with pytest.raises(ValueError, match='written by the bag writer itself'):
        bag.BagWriter(tmp_path / 'b', TOPICS, metadata={'rosbag2': {}})
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()
    writer = bag.BagWriter(tmp_path / 'c', TOPICS, metadata={})
    with pytest.raises(ValueError, match="'/nope' is not in the bag"):
        writer.write('/nope', b'', 0)
    with pytest.raises(ValueError, match='log_time_ns = -1'):
        writer.write('/clock', clock_cdr(0), -1)
    with pytest.raises(ValueError, match='topic /clock is already in the bag'):
        writer.add_topic(TOPICS[2])
    writer.close()
    with pytest.raises(ValueError, match='is closed'):
        writer.write('/clock', clock_cdr(0), 0)


# --- read_bag refusals -------------------------------------------------------------------

def test_read_refuses_what_is_not_a_bag(sample, tmp_path):
    with pytest.raises(ValueError, match='is not a directory'):
        bag.read_bag(sample / 'metadata.yaml')
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(ValueError, match='no .mcap file'):
        bag.read_bag(empty)
    no_meta = tmp_path / 'no_meta'
    shutil.copytree(sample, no_meta)
    (no_meta / 'metadata.yaml').unlink()
    with pytest.raises(ValueError, match='no metadata.yaml'):
        bag.read_bag(no_meta)
    junk = tmp_path / 'junk'
    shutil.copytree(sample, junk)
    (junk / 'sample_0.mcap').write_bytes(b'not an mcap file at all' * 10)
    with pytest.raises(ValueError, match='not an MCAP file'):
        bag.read_bag(junk)


def test_read_refuses_a_truncated_bag(sample, tmp_path):
    cut = tmp_path / 'cut'
    shutil.copytree(sample, cut)
    data = (cut / 'sample_0.mcap').read_bytes()
    (cut / 'sample_0.mcap').write_bytes(data[:len(data) // 2])
    with pytest.raises(ValueError, match=f'{cut}: truncated: run tether-hil bag recover {cut}'):
        bag.read_bag(cut)
    with pytest.raises(ValueError, match='truncated'):
        bag.info(cut)


def test_read_refuses_other_profiles(sample, tmp_path):
    other = tmp_path / 'other'
    shutil.copytree(sample, other)
    with open(other / 'sample_0.mcap', 'wb') as f:
        writer = Writer(f)
        writer.start(profile='ros1', library='test')
        writer.finish()
    with pytest.raises(ValueError, match="profile 'ros1', expected 'ros2'"):
        bag.read_bag(other)


def test_read_refuses_incompatible_versions(tmp_path, monkeypatch):
    monkeypatch.setattr(bag.format, 'VERSION', '0.2.0')
    write_sample(tmp_path / 'newer', n=2)
    monkeypatch.setattr(bag.format, 'VERSION', '0.1.7')
    expected = 'written by tether_hil 0.2.0, which this tether_hil 0.1.7 cannot read'
    with pytest.raises(ValueError, match=expected):
        bag.read_bag(tmp_path / 'newer')
    monkeypatch.setattr(bag.format, 'VERSION', '0.2.3')  # same 0.minor: readable
    assert len(bag.read_bag(tmp_path / 'newer').messages) == 6


def test_read_refuses_bags_of_other_writers(tmp_path):
    path = tmp_path / 'foreign'
    with RosbagsWriter(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/clock', CLOCK, typestore=TS)
        writer.write(conn, 5, clock_cdr(1))
    with pytest.raises(ValueError, match='no tether_hil.version metadata'):
        bag.read_bag(path)


# --- crash safety and recovery ------------------------------------------------------------

def copy_of_unclosed(writer: bag.BagWriter, to: Path) -> Path:
    """What a SIGKILL would leave: the files as they are on disk now."""
    shutil.copytree(writer.directory, to)
    return to


def test_flush_interval_bounds_what_an_unclosed_writer_loses(tmp_path):
    eager = bag.BagWriter(tmp_path / 'eager', TOPICS, metadata={}, flush_interval_s=1e-9)
    lazy = bag.BagWriter(tmp_path / 'lazy', TOPICS, metadata={}, flush_interval_s=1e9)
    for k in range(20):
        eager.write('/tether/state', state_cdr(k), k)
        lazy.write('/tether/state', state_cdr(k), k)
    killed_eager = copy_of_unclosed(eager, tmp_path / 'killed_eager')
    killed_lazy = copy_of_unclosed(lazy, tmp_path / 'killed_lazy')
    eager.close()
    lazy.close()
    meta = yaml.safe_load((killed_eager / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] == 0  # written at open
    with pytest.raises(ValueError, match='truncated'):
        bag.read_bag(killed_eager)
    report = bag.recover(killed_eager)
    assert report.messages_per_topic == {'/tether/state': 20, '/tether/tension_command': 0,
                                         '/clock': 0}
    assert report.last_log_time_ns == 19
    assert [m.data for m in bag.read_bag(killed_eager).messages] == [state_cdr(k)
                                                                     for k in range(20)]
    with pytest.raises(ValueError, match='before it wrote any message'):
        bag.recover(killed_lazy)  # all 20 were still in the open chunk


def test_recover_a_truncated_copy(tmp_path):
    full = write_sample(tmp_path / 'full', n=400, chunk_size=4096)
    with open(full / 'full_0.mcap', 'rb') as f:
        chunks = len(make_reader(f).get_summary().chunk_indexes)
    assert chunks > 10
    cut = tmp_path / 'cut'
    shutil.copytree(full, cut)
    data = (full / 'full_0.mcap').read_bytes()
    cut_size = int(len(data) * 0.6)
    (cut / 'full_0.mcap').write_bytes(data[:cut_size])

    report = bag.recover(cut)
    assert report.original == cut / 'full_0.mcap.orig'
    assert report.original.read_bytes() == data[:cut_size]
    assert report.bytes_dropped > 0 and report.bytes_kept + report.bytes_dropped == cut_size
    counts = report.messages_per_topic
    assert 100 < counts['/tether/state'] < 400
    assert abs(counts['/tether/state'] - counts['/clock']) <= 1

    recovered = bag.read_bag(cut)
    original = bag.read_bag(full)
    assert recovered.messages == original.messages[:len(recovered.messages)]
    assert recovered.end_ns == report.last_log_time_ns
    assert recovered.parameters == PARAMETERS and recovered.law == LAW
    assert recovered.version == tether_hil.__version__
    assert json.loads(recovered.recovered['messages_kept']) == report.message_count
    assert recovered.recovered['bytes_dropped'] == str(report.bytes_dropped)
    with Reader(cut) as reader:
        counts_read = {c.topic: c.msgcount for c in reader.connections}
    assert counts_read.pop(bag.RUN_RECORD_TOPIC) == BOUND + 1  # and the recovered mark
    assert counts_read == counts
    meta = yaml.safe_load((cut / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['relative_file_paths'] == ['full_0.mcap']
    assert bag.recover(cut).healthy  # a second recover has nothing to do
    (cut / 'full_0.mcap').write_bytes(data[:cut_size])
    with pytest.raises(ValueError, match='full_0.mcap.orig exists'):
        bag.recover(cut)


def test_recover_a_complete_bag_keeps_everything(sample):
    before = bag.read_bag(sample)
    files = {p.name: p.read_bytes() for p in sample.iterdir()}
    report = bag.recover(sample)
    assert report.healthy and report.original is None and report.bytes_dropped == 0
    assert {p.name: p.read_bytes() for p in sample.iterdir()} == files  # nothing changed
    after = bag.read_bag(sample)
    assert after.messages == before.messages and after.metadata == before.metadata


def test_recover_refuses_what_it_cannot_repair(tmp_path, sample):
    headless = tmp_path / 'headless'
    shutil.copytree(sample, headless)
    (headless / 'sample_0.mcap').write_bytes(b'\x89MCAP0\r\n\x01\x05')
    with pytest.raises(ValueError, match='cut before its header'):
        bag.recover(headless)
    junk = tmp_path / 'junk'
    shutil.copytree(sample, junk)
    (junk / 'sample_0.mcap').write_bytes(b'garbage!' * 10)
    with pytest.raises(ValueError, match='not an MCAP file'):
        bag.recover(junk)


# --- integrity: CRCs and the bound copies of the records -----------------------------------

def test_every_record_is_bound_as_a_message_in_the_chunks(sample):
    with open(sample / 'sample_0.mcap', 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        bound = dict(bag.format.parse_bound_record(m.data, 'sample') for _, _, m in
                     reader.iter_messages(topics=[bag.RUN_RECORD_TOPIC]))
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(bound) == {bag.VERSION_RECORD, bag.PARAMETERS_RECORD, bag.LAW_RECORD}
    assert all(bound[name] == records[name] for name in bound)
    assert bag.RUN_RECORD_TOPIC not in bag.read_bag(sample).topics  # the writer's own


def test_an_in_place_edit_fails_the_data_section_crc(sample):
    path = sample / 'sample_0.mcap'
    data = path.read_bytes()
    at = data.index(b'"lockstep"')
    path.write_bytes(data[:at] + b'"realtime"' + data[at + 10:])
    with pytest.raises(DamagedBagError, match='edited or corrupt: the data section does not '
                                              'match its CRC'):
        bag.read_bag(sample)
    with pytest.raises(DamagedBagError, match='edited or corrupt'):
        bag.info(sample)


def test_a_record_unlike_its_bound_copy_is_named(tmp_path):
    directory = tmp_path / 'forged'
    directory.mkdir()
    out = bag.writer.McapOut(directory / 'forged_0.mcap', 'forged_0.mcap', 4096)
    out.add_metadata(bag.VERSION_RECORD, bag.format.version_metadata())
    out.add_metadata(bag.LAW_RECORD, {'law': '"linear"'}, bind=False)
    out.add_topic(TOPICS[0])
    out.add_topic(bag.format.run_record_topic())
    out.write(bag.RUN_RECORD_TOPIC, bag.format.bound_record(bag.LAW_RECORD,
                                                            {'law': '"rupp"'}), 0, 0)
    out.write('/tether/state', state_cdr(0), 0, 0)
    out.finish_mcap()
    out.write_metadata_yaml()
    with pytest.raises(DamagedBagError, match='metadata record tether_hil.law differs from '
                                              "the copy written with the messages \\(in 'law'"):
        bag.read_bag(directory)


def test_a_bound_copy_that_is_not_one_is_refused():
    with pytest.raises(DamagedBagError, match='is not a bound record'):
        bag.format.parse_bound_record(b'\x00\x01\x00\x00\x05\x00\x00\x00[1]\x00\x00', 'here')
    name, record = bag.format.parse_bound_record(
        bag.format.bound_record('x', {'k': 'v'}), 'here')
    assert (name, record) == ('x', {'k': 'v'})
