"""compare: every law on one case, inside the band, and its figure."""
from __future__ import annotations

import json
from pathlib import Path

from tether_hil.cli import main

CONFIG = Path(__file__).resolve().parents[2] / 'config'
DEFAULT = CONFIG / 'default.yaml'


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_compare_smoke(tmp_path, capsys):
    code, out, err = run(capsys, 'compare', '--params-file', DEFAULT, '--tuned',
                         CONFIG / 'tuned.yaml', '--orbits', 0.3, '-o', tmp_path / 'c.png',
                         '--json', '--no-optimal')
    assert code == 0, err
    rows = json.loads(out)['runs']
    assert [r['law'] for r in rows] == ['linear', 'rupp', 'centre_manifold', 'tuned',
                                        'scheduled', 'pump']
    assert all(5.0 <= r['tension_min_N'] <= r['tension_max_N'] <= 100.0 for r in rows)
    assert (tmp_path / 'c.png').stat().st_size > 10_000
