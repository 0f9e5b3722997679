"""tether-hil robustness: one row per fault case, written whole (no rclpy)."""
from pathlib import Path

from tether_hil.cli import main

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'


def test_table_has_every_case_and_refuses_to_overwrite(capsys, tmp_path):
    out = tmp_path / 'robustness.md'
    assert main(['robustness', '--params-file', str(CONFIG), '--orbits', '3', '-o',
                 str(out)]) == 0
    rows = [line for line in out.read_text().splitlines() if line.startswith('| ')][1:]
    names = [r.split(' | ')[0][2:] for r in rows]
    assert names[0] == 'no fault' and '10% commands dropped' in names
    assert [n for n in names if n.startswith('delay')] == [
        f'delay {d} period(s) ({5 * d} s)' for d in range(1, 6)]
    assert sum(n.startswith('sensor noise') for n in names) == 3
    assert sum(n.startswith('actuator lag') for n in names) == 6
    nominal = rows[0].split(' | ')
    assert nominal[1] == 'yes' and nominal[3] == '1'  # damps; slowdown vs itself
    assert not list(tmp_path.glob('*.partial'))
    capsys.readouterr()
    before = out.read_text()
    assert main(['robustness', '--params-file', str(CONFIG), '--orbits', '3', '-o',
                 str(out)]) == 2
    assert 'exists; pass --overwrite' in capsys.readouterr().err
    assert out.read_text() == before
