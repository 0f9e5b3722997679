"""roa: the region of attraction of every law, each sample judged once."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from tether_hil.cli import main

CONFIG = Path(__file__).resolve().parents[2] / 'config'
SCHEDULED = CONFIG / 'scheduled.yaml'


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_roa_smoke(tmp_path, capsys):
    code, out, err = run(capsys, 'roa', '--params-file', SCHEDULED, '--samples', 6,
                         '--orbits', 1, '--jobs', 1, '--max-phi-deg', 20,
                         '-o', tmp_path / 'r.png', '--json')
    assert code == 0, err
    summary = json.loads(out)
    assert set(summary['laws']) == {'linear', 'rupp', 'centre_manifold', 'scheduled', 'pump'}
    for row in summary['laws'].values():
        assert row['converged'] + row['not converged'] + row['failed'] == pytest.approx(1.0)
    assert summary['trajectories'] == 5 * 6
    assert (tmp_path / 'r.png').stat().st_size > 10_000
    assert err.startswith('roa: 5 laws x 6 samples')  # what it does, on stderr
