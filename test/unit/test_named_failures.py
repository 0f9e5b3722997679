"""Tracebacks and unnamed failures (issue 24): bad input is refused by name, in one line,
with exit 2, before anything starts."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tether_hil.cli import main

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / 'config' / 'default.yaml'


def one_error_line(capsys) -> str:
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('tether-hil: error: '), err
    return lines[0]


def test_run_with_a_file_where_its_node_logs_go_is_one_line_exit_2(tmp_path, capsys):
    bag = tmp_path / 'X'
    (tmp_path / 'X.logs').write_text('not a folder')
    assert main(['run', '--params-file', str(DEFAULT), '--orbits', '0.1', '--bag',
                 str(bag)]) == 2
    line = one_error_line(capsys)
    assert f'the node logs go to {bag}.logs, which exists and is not a folder' in line
    assert not bag.exists()


@pytest.mark.parametrize('name, value', [('m_bar', 1e300), ('n_bar', -1e300),
                                         ('p_bar', 1e300)])
@pytest.mark.parametrize('verb', [['law'], ['simulate', '--orbits', '0.1']])
def test_an_absurd_manifold_parameter_is_refused_by_name(tmp_path, capsys, name, value,
                                                         verb):
    doc = yaml.safe_load(DEFAULT.read_text())
    doc['/**/tether_controller']['ros__parameters'][name] = value
    path = tmp_path / 'absurd.yaml'
    path.write_text(yaml.safe_dump(doc))
    assert main([verb[0], '--params-file', str(path), *verb[1:]]) == 2
    line = one_error_line(capsys)
    assert f'{name} = {value!r}: |{name}| ' in line and 'must be at most 1e+06' in line
