"""Damaged and edited bags against the bag tools: the crash catalogue of issue 13 as named
regression tests, the integrity design (CRCs and bound records), recover's mark, and a
seeded fuzz test. Every refusal is one line naming the file, exit 1 (damaged, edited, a
failed check) or 2 (not a bag, bad input), never a traceback, and writes nothing.

A short real bag (0.3 orbits, ``simulate --bag``) is made once per module.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import random
import shutil
import signal
import struct
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from tether_hil import bag
from tether_hil.cli import main
from tether_rig import messages, pairing

from bag_tools import (assert_one_line, fix_data_crc, make_short_bag, mcap_of, run_tool,
                       snapshot)

EXIT_CODES = {0, 1, 2}  # ok, check failed / damaged, not a bag / bad input


def chunk_offsets(directory: Path) -> list[tuple[int, int]]:
    """(start, length) of each chunk record's compressed payload region in the MCAP file."""
    with open(mcap_of(directory), 'rb') as f:
        summary = make_reader(f).get_summary()
    return [(ci.chunk_start_offset, ci.chunk_length) for ci in summary.chunk_indexes]


def edit_in_place(directory: Path, old: bytes, new: bytes) -> None:
    """Replace the first ``old`` in the MCAP file with ``new`` (same length)."""
    assert len(old) == len(new)
    path = mcap_of(directory)
    data = path.read_bytes()
    at = data.find(old)
    assert at >= 0, old
    path.write_bytes(data[:at] + new + data[at + len(old):])


@pytest.fixture(scope='module')
def short_bag(tmp_path_factory) -> Path:
    return make_short_bag(tmp_path_factory.mktemp('short') / 'short')


@pytest.fixture
def copy(short_bag, tmp_path) -> Path:
    """A fresh copy of the short bag, to damage."""
    return Path(shutil.copytree(short_bag, tmp_path / 'b'))


def refused_everywhere(capsys, directory: Path, status: int, *needles: str,
                       tmp_path: Path) -> None:
    """info, check and plot refuse ``directory`` alike and change nothing."""
    before = snapshot(directory)
    png = tmp_path / 'refused.png'
    for argv in (('info',), ('check',), ('check', '--json'), ('plot', '-o', str(png))):
        assert_one_line(*run_tool(capsys, 'bag', argv[0], str(directory), *argv[1:]),
                        status, *needles)
    assert not png.exists()
    assert snapshot(directory) == before


# --- the crash catalogue (issue 13) ------------------------------------------------------

def test_flipped_bit_inside_a_zstd_chunk(capsys, copy, tmp_path):
    start, length = chunk_offsets(copy)[0]
    path = mcap_of(copy)
    data = bytearray(path.read_bytes())
    data[start + length // 2] ^= 0x10
    path.write_bytes(bytes(data))
    refused_everywhere(capsys, copy, 1, str(path), 'edited or corrupt', tmp_path=tmp_path)
    code, out, err = run_tool(capsys, 'bag', 'recover', str(copy))
    if code:  # the first chunk holds the topics: nothing may be left to recover
        assert_one_line(code, out, err, 2, str(path))
    else:
        assert 'recovered' in out and bag.read_bag(copy).recovered is not None


def test_recover_on_a_corrupt_record_length(capsys, short_bag, copy):
    start, _ = chunk_offsets(copy)[1]
    path = mcap_of(copy)
    data = bytearray(path.read_bytes())
    struct.pack_into('<Q', data, start + 1, 2 ** 62)  # the second chunk's length
    path.write_bytes(bytes(data))
    code, out, err = run_tool(capsys, 'bag', 'recover', str(copy))
    assert code == 0, err
    recovered = bag.read_bag(copy)
    assert recovered.recovered is not None and int(recovered.recovered['bytes_dropped']) > 0
    assert 0 < len(recovered.messages) < len(bag.read_bag(short_bag).messages)


def test_recover_when_metadata_yaml_is_a_directory(capsys, copy):
    mcap = mcap_of(copy)
    mcap.write_bytes(mcap.read_bytes()[:-100])
    (copy / 'metadata.yaml').unlink()
    (copy / 'metadata.yaml').mkdir()
    before = snapshot(copy)
    assert_one_line(*run_tool(capsys, 'bag', 'recover', str(copy)), 2,
                    f'{copy / "metadata.yaml"} is not a file')
    assert snapshot(copy) == before


def test_parameters_record_that_is_a_json_list(rewrite, capsys, short_bag, tmp_path):
    listed = rewrite(short_bag, tmp_path / 'listed', edit_metadata=lambda md: dict(
        md, **{bag.PARAMETERS_RECORD: dict(md[bag.PARAMETERS_RECORD], tether_plant='[1, 2]')}))
    refused_everywhere(capsys, listed, 1, str(listed), "'tether_plant' is [1, 2], not a JSON "
                       'object', tmp_path=tmp_path)


def infinite_phi(token: str | None):
    """An edit of the true state at step 50: phi infinite, sealed again with ``token`` (the
    plant's own state; None: left unsealed, as from before the state seal)."""
    def edit(i: int, m):
        if m.topic == '/' + messages.STATE_TRUE_TOPIC and m.log_time_ns == 50 * 5 * 10 ** 9:
            msg = messages.deserialize(m.data, m.topic)
            msg.position[0] = math.inf
            msg.header.frame_id = pairing.state_body(msg.header.frame_id)
            if token is not None:
                messages.seal_state(msg, token, m.topic)
            return m._replace(data=messages.serialize(msg))
        return m
    return edit


def test_an_infinite_state_is_one_line_exit_1(rewrite, capsys, short_bag, tmp_path):
    token = bag.read_bag(short_bag).parameters['tether_plant']['pairing_token']
    bad = rewrite(short_bag, tmp_path / 'inf', infinite_phi(token))
    line = assert_one_line(*run_tool(capsys, 'bag', 'check', str(bad)), 1, str(bad),
                           f'on /{messages.STATE_TRUE_TOPIC} is malformed')
    assert 'phi=inf' in line


def test_an_unsealed_infinite_state_is_a_foreign_one(rewrite, capsys, short_bag, tmp_path):
    """Not the plant's (no seal, in a bag of sealed states): counted and left out."""
    bad = rewrite(short_bag, tmp_path / 'inf', infinite_phi(None))
    code, out, _ = run_tool(capsys, 'bag', 'check', str(bad))
    assert code == 1
    assert 'FAIL state integrity: 1 recorded state(s) not sealed by the plant' in out


def test_decode_errors_name_the_file_and_the_message(rewrite, capsys, short_bag, tmp_path):
    def garbage(i, m):
        return m._replace(data=b'\x00\x01\x00\x00garbage') if i == 41 else m
    bad = rewrite(short_bag, tmp_path / 'garbage', garbage)
    for argv in (('check',), ('plot', '-o', str(tmp_path / 'g.png'))):
        assert_one_line(*run_tool(capsys, 'bag', argv[0], str(bad), *argv[1:]), 1,
                        f'{bad}: message 41 on ', 'does not decode')
    assert not (tmp_path / 'g.png').exists()


def test_huge_quoted_values_are_cut(capsys, copy, tmp_path):
    info = yaml.safe_load((copy / 'metadata.yaml').read_text())
    info['rosbag2_bagfile_information']['storage_identifier'] = 'x' * 10_000_000
    (copy / 'metadata.yaml').write_text(yaml.safe_dump(info))
    line = assert_one_line(*run_tool(capsys, 'bag', 'check', str(copy)), 2,
                           'storage', '(10000002 characters)')
    assert len(line) < 400


def test_a_huge_metadata_yaml_is_refused_unread(capsys, copy, tmp_path):
    with open(copy / 'metadata.yaml', 'a') as f:
        f.write('#' * (bag.reader.MAX_METADATA_YAML + 1))
    refused_everywhere(capsys, copy, 1, 'more than a rosbag2 metadata.yaml', tmp_path=tmp_path)


def test_one_state_is_a_finding_not_a_zero_size_array_error(rewrite, capsys, short_bag, tmp_path):
    one = rewrite(short_bag, tmp_path / 'one', lambda i, m: m if m.log_time_ns == 0 else None)
    code, out, err = run_tool(capsys, 'bag', 'check', str(one))
    assert code == 1 and err == ''
    assert 'FAIL continuity: fewer than two states recorded' in out
    assert 'zero-size' not in out
    assert_one_line(*run_tool(capsys, 'bag', 'plot', str(one), '-o', str(tmp_path / 'o.png')),
                    2, 'a plot needs two states at least')


def test_plot_output_is_checked_before_the_bag_is_read(capsys, short_bag, tmp_path):
    assert_one_line(*run_tool(capsys, 'bag', 'plot', str(short_bag), '-o',
                              str(tmp_path / 'missing' / 'p.png')), 2, 'does not exist')
    assert_one_line(*run_tool(capsys, 'bag', 'plot', str(short_bag), '-o', str(tmp_path)), 2,
                    'is a folder')
    assert not (tmp_path / 'missing').exists()


def test_plot_of_a_law_record_without_its_numbers_is_one_line(rewrite, capsys, short_bag,
                                                              tmp_path):
    def strip(md):
        return dict(md, **{bag.LAW_RECORD: {'law': '"centre_manifold"'}})
    bad = rewrite(short_bag, tmp_path / 'lawless', edit_metadata=strip)
    assert_one_line(*run_tool(capsys, 'bag', 'plot', str(bad), '-o', str(tmp_path / 'p.png')),
                    1, f'{bad}: the tether_hil.law record lacks or mistypes orbit_rate, a1')
    assert not (tmp_path / 'p.png').exists()


# --- edited records (issue 13, Deliver 2) --------------------------------------------------

IN_PLACE_EDITS = {
    'tension_max 100 -> 900': (b'"tension_max": 100', b'"tension_max": 900'),
    'initial_offset': (b'"initial_offset": [0.17', b'"initial_offset": [0.27'),
    'mode': (b'"mode": "lockstep"', b'"mode": "realtime"'),
    'stop_after_steps': (b'"stop_after_steps": 326', b'"stop_after_steps": 999'),
    'law record': (b'"centre_manifold"', b'"rupp"           '),
    'law record renamed (deleted)': (b'tether_hil.law', b'tether_hil.lax'),
}


@pytest.mark.parametrize('case', IN_PLACE_EDITS)
@pytest.mark.parametrize('forger_fixes_the_crc', [False, True])
def test_an_in_place_edit_of_a_record_fails_as_edited(capsys, copy, tmp_path, case,
                                                      forger_fixes_the_crc):
    old, new = IN_PLACE_EDITS[case]
    edit_in_place(copy, old, new)
    if forger_fixes_the_crc:
        fix_data_crc(mcap_of(copy))
        needle = 'edited or corrupt: metadata record'  # the bound copy tells
    else:
        needle = 'the data section does not match its CRC'
    refused_everywhere(capsys, copy, 1, str(mcap_of(copy)), needle, tmp_path=tmp_path)


def test_a_raised_message_count_in_metadata_yaml_fails_as_edited(capsys, copy, tmp_path):
    """A writer's metadata.yaml never counts more than its MCAP (a recorder killed between
    the MCAP's footer and the final metadata.yaml leaves an earlier, smaller count): a count
    edited upwards is an edit, not a cut that ``bag recover`` would make pass."""
    meta = copy / 'metadata.yaml'
    text = meta.read_text()
    count = yaml.safe_load(text)['rosbag2_bagfile_information']['message_count']
    old = f'message_count: {count}\n'
    assert old in text
    meta.write_text(text.replace(old, f'message_count: {count + 1}\n', 1))
    line = f'{mcap_of(copy)}: edited or corrupt: metadata.yaml says {count + 1} messages'
    refused_everywhere(capsys, copy, 1, line, tmp_path=tmp_path)


def test_an_emptied_node_record_fails_as_edited(capsys, copy, tmp_path):
    data = mcap_of(copy).read_bytes()
    start = data.find(b'{"actuator_rate_limit"')  # the plant's record
    end = data.find(b'}', start) + 1
    blank = b'{' + b' ' * (end - start - 2) + b'}'
    edit_in_place(copy, data[start:end], blank)
    fix_data_crc(mcap_of(copy))
    refused_everywhere(capsys, copy, 1, 'differs from the copy written with the messages',
                       tmp_path=tmp_path)


def test_a_rewritten_bag_without_its_law_record_fails_the_law_check(
        rewrite, capsys, short_bag, tmp_path):
    lawless = rewrite(short_bag, tmp_path / 'lawless', edit_metadata=lambda md: {
        k: v for k, v in md.items() if k != bag.LAW_RECORD})
    code, out, _ = run_tool(capsys, 'bag', 'check', str(lawless))
    assert code == 1 and 'FAIL law record: the bag has no law record' in out


def test_a_rewritten_law_record_fails_against_the_rederived_law(
        rewrite, capsys, short_bag, tmp_path):
    def forge(md):
        law = dict(md[bag.LAW_RECORD], predicted_decay_per_orbit='400.0')
        return dict(md, **{bag.LAW_RECORD: law})
    forged = rewrite(short_bag, tmp_path / 'forged', edit_metadata=forge)
    code, out, _ = run_tool(capsys, 'bag', 'check', str(forged))
    assert code == 1
    assert 'FAIL law record: differs from the law the recorded parameters derive, in ' \
        'predicted_decay_per_orbit' in out


def test_a_run_cut_short_fails_and_says_where_it_stops(rewrite, capsys, short_bag, tmp_path):
    cut = rewrite(short_bag, tmp_path / 'cut', lambda i, m: m if m.log_time_ns <= 198 * 5e9
                  else None)
    code, out, _ = run_tool(capsys, 'bag', 'check', str(cut))
    assert code == 1
    assert 'FAIL planned length: cut short or overrun: the states stop at step 198 ' \
        '(t = 990 s) of 326 planned' in out


def test_a_forged_initial_offset_fails(rewrite, capsys, short_bag, tmp_path):
    def forge(md):
        params = {k: json.loads(v) for k, v in md[bag.PARAMETERS_RECORD].items()}
        params['tether_plant']['initial_offset'][0] += 1e-3
        return dict(md, **{bag.PARAMETERS_RECORD: bag.parameters_metadata(params)})
    forged = rewrite(short_bag, tmp_path / 'offset', edit_metadata=forge)
    code, out, _ = run_tool(capsys, 'bag', 'check', str(forged))
    assert code == 1 and 'FAIL initial offset: first state at 0 ns: phi ' in out


@pytest.mark.parametrize('spacing_s, verdict', [(0.05, 'PASS mode: realtime: states 0.05 s'),
                                                (1.0, 'FAIL mode: realtime: states 1 s')])
def test_realtime_mode_is_held_to_its_wall_pacing(rewrite, capsys, short_bag, tmp_path,
                                                  spacing_s, verdict):
    """A realtime run at time_scale 100 sends a state every 0.05 s of wall time."""
    def realtime(md):
        params = {k: json.loads(v) for k, v in md[bag.PARAMETERS_RECORD].items()}
        params['tether_plant'].update(mode='realtime', time_scale=100.0)
        params['tether_recorder'] = {'bag_path': 'b', 'overwrite': False}
        return dict(md, **{bag.PARAMETERS_RECORD: bag.parameters_metadata(params)})

    def paced(i, m):
        if m.topic != '/' + messages.STATE_TOPIC:
            return m
        return m._replace(publish_time_ns=10 ** 18 + round(m.log_time_ns / 5e9 * spacing_s
                                                           * 1e9))
    bad = rewrite(short_bag, tmp_path / 'rt', paced, realtime)
    code, out, _ = run_tool(capsys, 'bag', 'check', str(bad))
    assert verdict in out and code == (0 if verdict.startswith('PASS') else 1), out


# --- recover: healthy bags, the mark -----------------------------------------------------

def test_recover_on_a_healthy_bag_changes_nothing(capsys, copy):
    before = snapshot(copy)
    code, out, err = run_tool(capsys, 'bag', 'recover', str(copy), '--json')
    assert code == 0 and err == ''
    report = json.loads(out)
    assert report['healthy'] is True and report['original'] is None
    assert snapshot(copy) == before


def test_a_recovered_bag_carries_a_mark_that_check_reports(capsys, copy):
    mcap = mcap_of(copy)
    mcap.write_bytes(mcap.read_bytes()[:len(mcap.read_bytes()) * 2 // 3])
    code, out, err = run_tool(capsys, 'bag', 'recover', str(copy))
    assert code == 0, err
    info = bag.info(copy)
    assert info['recovered']['by'].startswith('tether_hil ')
    code, out, _ = run_tool(capsys, 'bag', 'check', str(copy))
    assert code == 1  # cut short
    assert 'WARN recovered: repaired by tether-hil bag recover (' in out
    assert 'FAIL planned length: cut short' in out
    code, out, _ = run_tool(capsys, 'bag', 'check', str(copy), '--json')
    findings = {f['check']: f for f in json.loads(out)['findings']}
    assert findings['recovered']['status'] == 'WARN' and findings['recovered']['ok'] is True


def test_recover_does_not_launder_an_edited_record(capsys, copy, tmp_path):
    edit_in_place(copy, *IN_PLACE_EDITS['tension_max 100 -> 900'])
    before = snapshot(copy)
    assert_one_line(*run_tool(capsys, 'bag', 'recover', str(copy)), 1,
                    f'{copy}: not truncated but edited or corrupt: the data section does not '
                    'match its CRC', 'not an edited one')  # whole to its data end: no cut
    assert snapshot(copy) == before


# --- output: JSON, SKIP, progress ----------------------------------------------------------

def test_check_json_is_typed_json_with_skip_labels(capsys, short_bag):
    code, out, err = run_tool(capsys, 'bag', 'check', str(short_bag), '--json')
    assert code == 0 and err == ''
    report = json.loads(out)
    assert report['ok'] is True and report['path'] == str(short_bag)
    assert set(report['counts']) == {'pass', 'fail', 'skip', 'warn'}
    assert all(isinstance(v, int) for v in report['counts'].values())
    decay = next(f for f in report['findings'] if f['check'] == 'decay')
    assert decay['status'] == 'SKIP' and decay['ok'] is True  # 0.3 orbits: too short
    code, out, _ = run_tool(capsys, 'bag', 'check', str(short_bag))
    assert 'SKIP decay: not checked: 326 steps (0.3001 orbits) recorded' in out
    assert 'PASS decay' not in out


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_check_and_plot_show_progress_on_a_terminal_and_no_line_off_one_within_10_s(
        capsys, short_bag, tmp_path, monkeypatch):
    for argv in (('check',), ('plot', '-o', str(tmp_path / 'p.png'), '--overwrite')):
        code, _, err = run_tool(capsys, 'bag', argv[0], str(short_bag), *argv[1:])
        assert code == 0 and err == ''  # not a terminal, and done within 10 s: no line
        terminal = Terminal()
        monkeypatch.setattr(sys, 'stderr', terminal)
        assert main(['bag', argv[0], str(short_bag), *argv[1:]]) == 0
        monkeypatch.undo()
        shown = terminal.getvalue()
        assert f'bag {argv[0]}: reading: 100.0 %' in shown and 'messages)' in shown
        assert f'bag {argv[0]}: decoding: 100.0 %' in shown
        assert ('bag check: checking: 100.0 %' in shown) == (argv[0] == 'check')


# --- fuzz: seeded random damage of a real bag -------------------------------------------

FUZZ_SEED = 13
FUZZ_CASES = 60
FUZZ_DEADLINE_S = 120.0  # per tool call: a hang fails the case instead of the session


@contextlib.contextmanager
def deadline(seconds: float):
    def expire(signum, frame):
        raise TimeoutError(f'a bag tool ran past its {seconds:g} s deadline')
    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def flip_bits(path: Path, rng: random.Random, count: int) -> str:
    data = bytearray(path.read_bytes())
    spots = [rng.randrange(len(data) * 8) for _ in range(count)]
    for bit in spots:
        data[bit // 8] ^= 1 << bit % 8
    path.write_bytes(bytes(data))
    return f'flip bits {spots} of {path.name}'


def truncate(path: Path, rng: random.Random) -> str:
    size = rng.randrange(path.stat().st_size)
    path.write_bytes(path.read_bytes()[:size])
    return f'truncate {path.name} to {size} bytes'


def edit_record(path: Path, rng: random.Random) -> str:
    """Overwrite a few bytes inside a metadata record or a chunk's header."""
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    regions = [(m.offset, m.length) for m in summary.metadata_indexes] + [
        (c.chunk_start_offset, 64) for c in summary.chunk_indexes]
    start, length = rng.choice(regions)
    at = start + rng.randrange(length)
    junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    data = path.read_bytes()
    path.write_bytes(data[:at] + junk + data[at + len(junk):])
    return f'write {junk.hex()} at byte {at} of {path.name}'


def damage(directory: Path, rng: random.Random) -> str:
    mcap, meta = mcap_of(directory), directory / 'metadata.yaml'
    kind = rng.choice(['flip', 'flip', 'flip', 'truncate', 'record', 'record', 'yaml',
                       'delete'])
    if kind == 'flip':
        return flip_bits(mcap, rng, rng.randint(1, 4))
    if kind == 'truncate':
        return truncate(mcap, rng)
    if kind == 'record':
        return edit_record(mcap, rng)
    if kind == 'yaml':
        return flip_bits(meta, rng, rng.randint(1, 3))
    victim = rng.choice([mcap, meta])
    victim.unlink()
    return f'delete {victim.name}'


@pytest.mark.parametrize('case', range(FUZZ_CASES))
def test_fuzz_damaged_bags(capsys, short_bag, tmp_path, case):
    rng = random.Random(FUZZ_SEED * 1000 + case)
    directory = Path(shutil.copytree(short_bag, tmp_path / 'b'))
    what = damage(directory, rng)
    png = tmp_path / 'fuzz.png'
    for argv in (('info',), ('check', '--json'), ('plot', '-o', str(png)), ('recover',)):
        before = snapshot(directory)
        with deadline(FUZZ_DEADLINE_S):
            code = main(['bag', argv[0], str(directory), *argv[1:]])  # no traceback: returns
        out, err = capsys.readouterr()
        assert code in EXIT_CODES, (what, argv, err)
        if argv[0] == 'check' and (code == 0 or out):  # a report: JSON, even if it fails
            assert json.loads(out)['ok'] is (code == 0) and err == '', (what, err)
        elif code:  # a refusal
            lines = err.splitlines()
            assert out == '' and len(lines) == 1, (what, out, err)
            assert lines[0].startswith('tether-hil: error: ') and len(lines[0]) < 1000
            assert snapshot(directory) == before, (what, argv)  # nothing written
        if argv[0] != 'recover':
            assert snapshot(directory) == before, (what, argv)  # readers never write
        if argv[0] == 'plot':
            assert png.exists() == (code == 0), (what, err)
