"""Issue 22: a bag records the platform it was made on, and ``bag check`` tells "this bag
was changed" from "this machine computes differently": the controller replay runs the
bag's own law record, and a law record that differs from a fresh derivation only by float
rounding is a warning naming both platforms.

A short real bag (0.3 orbits, ``simulate --bag``) is made once per module; edited copies
are written again through the bag writer (``rewrite``), so they pass the integrity checks.
"""
from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from tether_hil import bag
from tether_hil.analysis.replay.checks import check_bag
from tether_hil.analysis.replay.law_record import rounding_apart
from tether_hil.bag.platform import platform_line, platform_metadata, platform_record
from tether_hil.cli import main

ROOT = Path(__file__).resolve().parents[2]
THIS_MACHINE = platform_line(platform_record())


@pytest.fixture(scope='module')
def short_bag(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp('short') / 'short'
    assert main(['simulate', '--params-file', str(ROOT / 'config' / 'default.yaml'),
                 '--orbits', '0.3', '--bag', str(directory)]) == 0
    return directory


def findings(directory: Path) -> dict[str, object]:
    return {f.check: f for f in check_bag(directory).findings}


def edit_law(rewrite, src: Path, dst: Path, **changes) -> Path:
    """``src`` with law record values replaced (key -> new JSON value, None: dropped)."""
    def edit(records):
        law = {k: v for k, v in records[bag.LAW_RECORD].items() if changes.get(k, 1) is not None}
        law.update({k: json.dumps(v) for k, v in changes.items() if v is not None})
        return dict(records, **{bag.LAW_RECORD: law})
    return rewrite(src, dst, edit_metadata=edit)


def recorded(directory: Path, key: str):
    return bag.read_bag(directory).law[key]


def test_the_platform_record_names_cpu_numpy_blas_glibc_python_machine():
    record = platform_record()
    assert set(record) == {'machine', 'python', 'cpu', 'numpy', 'blas', 'glibc'}
    assert set(record['cpu']) == {'model', 'vendor', 'flags'}
    assert set(record['numpy']) == {'version', 'baseline', 'dispatch'}
    assert set(record['blas']) == {'name', 'version', 'core'}
    assert record['numpy']['version'] == np.__version__
    assert json.loads(json.dumps(record)) == record
    assert platform_line(None) == 'not recorded'
    assert f'numpy {np.__version__}' in THIS_MACHINE


def test_a_bag_records_its_platform_and_bag_info_shows_it(short_bag, capsys):
    assert bag.read_bag(short_bag).platform == platform_record()
    assert main(['bag', 'info', str(short_bag), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['platform'] == platform_record()


def test_a_bag_without_a_platform_record_reads_as_not_recorded(short_bag, rewrite, tmp_path,
                                                               capsys):
    older = rewrite(short_bag, tmp_path / 'older', edit_metadata=lambda md: {
        k: v for k, v in md.items() if k != bag.PLATFORM_RECORD})
    assert bag.read_bag(older).platform is None
    assert main(['bag', 'info', str(older), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['platform'] is None
    assert main(['bag', 'info', str(older)]) == 0
    assert [line.split() for line in capsys.readouterr().out.splitlines()
            if line.split()[:1] == ['platform']] == [['platform', 'not', 'recorded']]
    assert check_bag(older).ok


def test_the_short_bag_replays_its_own_law_record(short_bag):
    found = findings(short_bag)
    assert found['law record'].status == 'PASS'
    assert found['controller replay'].detail == \
        "326 commands recomputed bit for bit from the bag's law record"


def test_a_law_record_one_ulp_off_warns_naming_both_platforms(short_bag, rewrite, tmp_path):
    """Another machine's derivation: n_bar one ulp away. The commands replay from the
    record itself, so only the law record check notes the difference."""
    n_bar = recorded(short_bag, 'n_bar')
    other = dict(platform_record(), cpu={'model': 'Other CPU', 'vendor': None, 'flags': []})

    def edit(records):
        law = dict(records[bag.LAW_RECORD], n_bar=json.dumps(float(np.nextafter(n_bar, 0.0))))
        return dict(records, **{bag.LAW_RECORD: law,
                                bag.PLATFORM_RECORD: platform_metadata(other)})
    found = findings(rewrite(short_bag, tmp_path / 'ulp', edit_metadata=edit))
    law = found['law record']
    assert law.status == 'WARN' and law.ok
    assert 'up to float rounding (1 field(s) differ, worst n_bar by' in law.detail
    assert f'bag made on: {platform_line(other)}; this machine: {THIS_MACHINE}' in law.detail
    assert 'Other CPU' in law.detail
    assert all(f.ok for f in found.values())


def test_a_rounding_difference_in_a_bag_without_a_platform_record_says_not_recorded(
        short_bag, rewrite, tmp_path):
    u20 = recorded(short_bag, 'u20')

    def edit(records):
        law = dict(records[bag.LAW_RECORD], u20=json.dumps(u20 * (1.0 + 1e-12)))
        return {k: v for k, v in dict(records, **{bag.LAW_RECORD: law}).items()
                if k != bag.PLATFORM_RECORD}
    law = findings(rewrite(short_bag, tmp_path / 'old', edit_metadata=edit))['law record']
    assert law.status == 'WARN'
    assert f'bag made on: not recorded; this machine: {THIS_MACHINE}' in law.detail


def test_a_law_record_changed_by_1e_6_fails(short_bag, rewrite, tmp_path):
    n_bar = recorded(short_bag, 'n_bar')
    found = findings(edit_law(rewrite, short_bag, tmp_path / 'e6', n_bar=n_bar * (1 + 1e-6)))
    assert found['law record'].status == 'FAIL'
    assert found['law record'].detail == \
        'differs from the law the recorded parameters derive, in n_bar'


def test_a_parameter_echoed_in_the_law_record_is_held_exactly(short_bag, rewrite, tmp_path):
    m_bar = recorded(short_bag, 'm_bar')
    found = findings(edit_law(rewrite, short_bag, tmp_path / 'm', m_bar=float(
        np.nextafter(m_bar, np.inf))))
    assert found['law record'].status == 'FAIL'


def test_the_controller_replays_the_gains_of_the_law_record(short_bag, rewrite, tmp_path):
    """K changed in the record: the commands no longer follow from it."""
    k = recorded(short_bag, 'k')
    found = findings(edit_law(rewrite, short_bag, tmp_path / 'k',
                              k=[k[0] * (1 + 1e-6)] + k[1:]))
    assert found['controller replay'].status == 'FAIL'
    assert 'commands differ from the law' in found['controller replay'].detail
    assert found['law record'].status == 'FAIL'


def test_a_law_record_without_its_coefficients_fails_the_controller_replay(
        short_bag, rewrite, tmp_path):
    found = findings(edit_law(rewrite, short_bag, tmp_path / 'bare', u20=None, k='0'))
    assert found['controller replay'].detail == \
        'not checked: the law record lacks or mistypes k, u20'
    assert not found['controller replay'].ok


@pytest.mark.parametrize('a, b, apart', [
    (1.0, 1.0, 0.0), ([1.0, 2.0], [1.0, 2.0 * (1 + 1e-12)], pytest.approx(1e-12)),
    ({'x': [5.0, 3e-18]}, {'x': [5.0, -1e-18]}, 0.0),  # noise beside 5: zero by symmetry
    ({'x': 1.0}, {'y': 1.0}, None), ([1.0], [1.0, 2.0], None), ('a', 'b', None),
    (1.0, 'a', None), (float('nan'), 1.0, None)])
def test_rounding_apart(a, b, apart):
    assert rounding_apart(a, b) == apart


def test_bag_info_text_shows_the_platform_line(short_bag):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(['bag', 'info', str(short_bag)]) == 0
    assert [line.split(None, 1)[1] for line in out.getvalue().splitlines()
            if line.split()[:1] == ['platform']] == [THIS_MACHINE]
