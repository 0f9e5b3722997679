"""Forgeries cheaper than a rewrite, and recover (issue 24): a bag with foreign commands
whose commands are moved to /clock in place (chunks recompressed into their slots, CRCs
fixed), the plant's recorded refusals against the unsealed commands in the bag, recover
on an edited bag, on a corrupt one and on a bag still being written.

The bag under test is the short bag of ``test_bag_damage`` made into a paired run, as
``tether-hil run`` records one with a foreign publisher: commands sealed with a pairing
token, ``FOREIGN`` unsealed commands beside them, /clock, and the plant's sealed
``/diagnostics`` status counting the ones it refused.
"""
from __future__ import annotations

import json
import shutil
import struct
import zlib
from pathlib import Path

import pytest
import zstandard
from mcap.reader import make_reader

from tether_hil import bag
from tether_rig import messages, pairing
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE

from bag_tools import (assert_one_line, fix_data_crc, make_short_bag, mcap_of, run_tool,
                       snapshot)

TOKEN = 'run-0123456789abcdef0123456789abcdef'
INSTANCE = 'c0ffee00'
FOREIGN = 7  # unsealed commands a rogue published (and the plant refused)
ROGUE = 'rogue'  # their frame_id


def topic_spec(topic: str) -> bag.TopicSpec:
    msg_type = messages.message_type(topic)
    return bag.TopicSpec('/' + topic.lstrip('/'), messages.type_name(msg_type),
                         messages.message_definition(msg_type),
                         bag.qos_yaml([bag.QosProfile('reliable', 'volatile', 'keep_last', 10)]))


def plant_status(stamp_ns: int, refused: int, token: str = TOKEN) -> bytes:
    return messages.serialize(messages.diagnostics_msg(
        stamp_ns, PLANT_NODE, 'WARN', f'{refused} foreign command(s) refused',
        {'step': 1, 'foreign_commands': refused}, token))


def paired_run(src: Path, dst: Path, foreign: int = FOREIGN, refused: int = FOREIGN,
               rogue_statuses: tuple[bytes, ...] = (), second_instance: bool = False) -> Path:
    """``src`` as a paired run: sealed commands, ``foreign`` unsealed ones (``second
    instance``: the same commands sealed by a second controller instance, which the plant
    refuses too), /clock, a last plant status saying it refused ``refused``, then
    ``rogue_statuses`` on /diagnostics."""
    original = bag.read_bag(src)
    metadata = {k: v for k, v in original.metadata.items() if k not in bag.WRITER_RECORDS}
    params = {n: json.loads(v) for n, v in metadata[bag.PARAMETERS_RECORD].items()}
    for node in (PLANT_NODE, CONTROLLER_NODE):
        params[node]['pairing_token'] = TOKEN
    metadata[bag.PARAMETERS_RECORD] = bag.parameters_metadata(params)
    topics = [bag.TopicSpec(t.name, t.type_name, t.definition, t.qos_yaml, t.type_hash)
              for t in original.topics.values()]
    topics += [topic_spec(t) for t in (messages.CLOCK_TOPIC, messages.DIAGNOSTICS_TOPIC)
               if '/' + t.lstrip('/') not in original.topics]
    command = '/' + messages.COMMAND_TOPIC
    written = 0
    with bag.BagWriter(dst, topics, metadata=metadata) as writer:
        for m in original.messages:
            if m.topic == command:
                msg = messages.deserialize(m.data, m.topic)
                stamp, tension, _ = messages.command_fields(msg)
                msg.header.frame_id = pairing.seal(TOKEN, INSTANCE, stamp, tension)
                writer.write(m.topic, messages.serialize(msg), m.log_time_ns, m.publish_time_ns)
                if written < foreign:
                    msg.header.frame_id = pairing.seal(TOKEN, 'deadbeef', stamp, tension) \
                        if second_instance else ROGUE
                    writer.write(m.topic, messages.serialize(msg), m.log_time_ns,
                                 m.publish_time_ns)
                    written += 1
            elif m.topic != '/clock':
                writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
            if m.topic == '/' + messages.STATE_TOPIC:
                writer.write('/clock', messages.serialize(messages.clock_msg(m.log_time_ns)),
                             m.log_time_ns, m.publish_time_ns)
        last = original.messages[-1].log_time_ns
        for data in (plant_status(last, refused),) + rogue_statuses:
            writer.write('/diagnostics', data, last, last)
    return dst


@pytest.fixture(scope='module')
def paired(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp('paired')
    return paired_run(make_short_bag(root / 'short'), root / 'paired')


def channel_ids(path: Path) -> dict[str, int]:
    with open(path, 'rb') as f:
        return {c.topic: c.id for c in make_reader(f).get_summary().channels.values()}


def move_foreign_commands_to_clock(directory: Path) -> int:
    """The issue's in-place forgery: each unsealed command's channel id becomes /clock's,
    each chunk recompressed into its old slot, chunk and data-section CRCs fixed; file
    length and summary unchanged. Returns the commands moved."""
    path = mcap_of(directory)
    ids = channel_ids(path)
    command, clock = ids['/' + messages.COMMAND_TOPIC], ids['/clock']
    data = bytearray(path.read_bytes())
    with open(path, 'rb') as f:
        chunks = [(c.chunk_start_offset, c.chunk_length)
                  for c in make_reader(f).get_summary().chunk_indexes]
    moved = 0
    for start, _ in chunks:
        body = start + 9  # opcode, record length
        at = body + 8 + 8 + 8 + 4  # start, end, uncompressed size, uncompressed crc
        (name_len,) = struct.unpack_from('<I', data, at)
        assert bytes(data[at + 4:at + 4 + name_len]) == b'zstd'
        records_at = at + 4 + name_len
        (old_len,) = struct.unpack_from('<Q', data, records_at)
        compressed = bytes(data[records_at + 8:records_at + 8 + old_len])
        plain = bytearray(zstandard.decompress(compressed))
        k, hit = 0, False
        while k < len(plain):
            opcode, length = plain[k], struct.unpack_from('<Q', plain, k + 1)[0]
            if opcode == 0x05 and struct.unpack_from('<H', plain, k + 9)[0] == command \
                    and ROGUE.encode() in plain[k + 9:k + 9 + length]:
                struct.pack_into('<H', plain, k + 9, clock)
                moved, hit = moved + 1, True
            k += 9 + length
        if not hit:
            continue
        packed = min((zstandard.ZstdCompressor(level=level).compress(bytes(plain))
                      for level in range(1, 20)), key=len)
        assert len(packed) <= old_len  # fits its slot; the rest of the slot is left as is
        struct.pack_into('<I', data, at - 4, zlib.crc32(plain))
        struct.pack_into('<Q', data, records_at, len(packed))
        data[records_at + 8:records_at + 8 + len(packed)] = packed
    size = len(path.read_bytes())
    path.write_bytes(bytes(data))
    fix_data_crc(path)
    assert len(path.read_bytes()) == size
    return moved


def test_the_paired_run_fails_on_its_foreign_commands(capsys, paired):
    code, out, _ = run_tool(capsys, 'bag', 'check', str(paired))
    assert code == 1 and f'FAIL command integrity: {FOREIGN} recorded command(s) not ' \
        'sealed' in out, out


def test_an_in_place_forgery_that_moves_commands_to_clock_fails(capsys, paired, tmp_path):
    forged = Path(shutil.copytree(paired, tmp_path / 'forged'))
    summary = mcap_of(forged).read_bytes()[-2000:]
    assert move_foreign_commands_to_clock(forged) == FOREIGN
    assert mcap_of(forged).read_bytes()[-2000:] == summary
    commands = bag.info(forged)['topics']['/' + messages.COMMAND_TOPIC]['count']
    line = assert_one_line(*run_tool(capsys, 'bag', 'check', str(forged)), 1,
                           'edited or corrupt', f'the chunks hold {commands - FOREIGN} '
                           f'messages on /{messages.COMMAND_TOPIC}, the Statistics record '
                           f'counts {commands}')
    assert 'messages on /clock' in line


def statistics_counts(path: Path, counts: dict[int, int]) -> None:
    """Set the Statistics record's count of each channel in ``counts`` and fix the summary
    CRC, as a forger who also edits the summary would."""
    data = bytearray(path.read_bytes())
    summary_start = struct.unpack_from('<Q', data, len(data) - 8 - 20)[0]
    with open(path, 'rb') as f:
        stats = make_reader(f).get_summary().statistics
    head = struct.pack('<QHIIII', stats.message_count, stats.schema_count,
                       stats.channel_count, stats.attachment_count, stats.metadata_count,
                       stats.chunk_count)
    at = data.find(head, summary_start) + len(head) + 8 + 8  # start and end times
    (size,) = struct.unpack_from('<I', data, at)
    for k in range(at + 4, at + 4 + size, 10):
        channel_id = struct.unpack_from('<H', data, k)[0]
        if channel_id in counts:
            struct.pack_into('<Q', data, k + 2, counts[channel_id])
    struct.pack_into('<I', data, len(data) - 8 - 4,
                     zlib.crc32(bytes(data[summary_start:len(data) - 8 - 4])))
    path.write_bytes(bytes(data))


def test_a_forgery_that_also_fixes_the_statistics_fails_on_metadata_yaml(capsys, paired,
                                                                         tmp_path):
    forged = Path(shutil.copytree(paired, tmp_path / 'stats'))
    move_foreign_commands_to_clock(forged)
    ids = channel_ids(mcap_of(forged))
    topics = bag.info(forged)['topics']
    command, clock = '/' + messages.COMMAND_TOPIC, '/clock'
    statistics_counts(mcap_of(forged), {ids[command]: topics[command]['count'] - FOREIGN,
                                        ids[clock]: topics[clock]['count'] + FOREIGN})
    assert_one_line(*run_tool(capsys, 'bag', 'check', str(forged)), 1, 'edited or corrupt',
                    f'it counts {topics[command]["count"]} messages on {command}, the MCAP\'s '
                    f'Statistics record {topics[command]["count"] - FOREIGN}')


def test_refusals_the_bag_does_not_hold_fail_with_both_numbers(capsys, short_bag_paired):
    code, out, _ = run_tool(capsys, 'bag', 'check', str(short_bag_paired))
    assert code == 1
    assert f'FAIL command integrity: the plant refused {FOREIGN} foreign command(s) (its ' \
        'last sealed /diagnostics status), but the bag holds 0 unsealed' in out, out


def test_refusals_of_a_second_controller_instance_are_not_missing_commands(capsys, tmp_path):
    second = paired_run(make_short_bag(tmp_path / 'short'), tmp_path / 'second',
                        second_instance=True)
    code, out, _ = run_tool(capsys, 'bag', 'check', str(second))
    assert code == 0 and 'PASS command integrity: ' in out, out


@pytest.fixture
def short_bag_paired(paired, rewrite, tmp_path) -> Path:
    """A whole-file rewrite of the paired run without its foreign commands, the plant's
    status kept: what a forger who rewrites the file but not the plant's report leaves."""
    def no_rogue(i, m):
        return None if m.topic == '/' + messages.COMMAND_TOPIC and ROGUE.encode() in m.data \
            else m
    return rewrite(paired, tmp_path / 'rewritten', no_rogue)


def test_a_rogue_status_under_the_plants_name_neither_crashes_nor_fails_the_run(tmp_path):
    from tether_hil.rig import run

    def rogue(value: str) -> bytes:
        return messages.serialize(messages.diagnostics_msg(
            10 ** 12, PLANT_NODE, 'WARN', 'rogue', {'foreign_commands': value}))
    healthy = paired_run(make_short_bag(tmp_path / 'short'), tmp_path / 'run', foreign=0,
                         refused=0, rogue_statuses=(rogue('nan'), rogue('5')))
    report = run.report(healthy, run.RunOutcome(True, 'plant finished', 1.0))
    loop = report['loop']
    assert loop['plant.foreign_commands'] == 0 and loop['foreign_commands'] == 0
    assert loop['foreign_statuses'] == 2
    assert run.exit_status(True, all(f.ok for f in report['checks']),
                           loop['foreign_commands']) == 0


def test_a_status_under_the_plants_name_without_its_seal_is_foreign():
    from tether_hil.analysis.replay.diagnostics import rig_statuses

    statuses: dict = {}
    assert rig_statuses(plant_status(1, 3), TOKEN, statuses) == 0
    assert statuses[PLANT_NODE]['foreign_commands'] == 3
    rogue = messages.serialize(messages.diagnostics_msg(
        2, PLANT_NODE, 'WARN', 'x', {'foreign_commands': 'nan'}))
    assert rig_statuses(rogue, TOKEN, statuses) == 1
    assert rig_statuses(plant_status(3, 5, token='run-another'), TOKEN, statuses) == 1
    assert statuses[PLANT_NODE]['foreign_commands'] == 3  # the plant's own, not the rogue's
    assert rig_statuses(b'\x00\x01\x00\x00junk', TOKEN, statuses) == 1


# --- recover ------------------------------------------------------------------------------

def test_recover_refuses_a_bag_whose_data_crc_is_wrong_but_chunks_hold(capsys, paired,
                                                                       tmp_path):
    forged = Path(shutil.copytree(paired, tmp_path / 'e'))
    path = mcap_of(forged)
    data = bytearray(path.read_bytes())
    data[len(bag.MCAP_MAGIC) + 20] ^= 1  # in the header record: no chunk changes
    path.write_bytes(bytes(data))
    before = snapshot(forged)
    assert_one_line(*run_tool(capsys, 'bag', 'recover', str(forged)), 1,
                    'not truncated but edited or corrupt', 'not an edited one')
    assert snapshot(forged) == before


def test_a_bag_recovered_from_a_corrupt_chunk_still_fails(capsys, paired, tmp_path):
    corrupt = Path(shutil.copytree(paired, tmp_path / 'c'))
    path = mcap_of(corrupt)
    with open(path, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 2  # the first holds the topics
    start, length = chunks[-1].chunk_start_offset, chunks[-1].chunk_length
    data = bytearray(path.read_bytes())
    data[start + length // 2] ^= 0x10
    path.write_bytes(bytes(data))
    fix_data_crc(path)  # only the chunk's own CRC tells
    code, out, err = run_tool(capsys, 'bag', 'recover', str(corrupt))
    assert code == 0, err
    assert bag.read_bag(corrupt).recovered['edited'].startswith(
        'edited or corrupt: ')
    code, out, _ = run_tool(capsys, 'bag', 'check', str(corrupt))
    assert code == 1 and 'FAIL recovered: repaired by tether-hil bag recover from a bag found ' \
        'edited or corrupt' in out, out


def test_recover_refuses_a_bag_still_being_recorded(capsys, tmp_path):
    topic = topic_spec(messages.CLOCK_TOPIC)
    with bag.BagWriter(tmp_path / 'live', [topic], metadata={}) as writer:
        for k in range(5):
            writer.write(topic.name, messages.serialize(messages.clock_msg(k)), k)
        writer._out.end_chunk()
        before = snapshot(tmp_path / 'live')
        line = assert_one_line(*run_tool(capsys, 'bag', 'recover', str(tmp_path / 'live')), 1,
                               f'{tmp_path / "live"}: still being recorded')
        assert snapshot(tmp_path / 'live') == before
    assert 'stop the run first' in line
    assert bag.read_bag(tmp_path / 'live').recovered is None  # finalised by its writer
