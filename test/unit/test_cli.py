"""tether-hil law / simulate: output keys, exit codes, the default case (no rclpy)."""
import json
import math
from pathlib import Path

import pytest

from tether_hil.cli import main

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_law_json_and_state_tension(capsys):
    code, out, _ = run(capsys, 'law', '--params-file', str(CONFIG / 'default.yaml'), '--json',
                       '--state', str(math.radians(5)), '0', '0', '0', '20000', '0')
    assert code == 0
    result = json.loads(out)
    assert result['lambda'] < 0.0
    assert result['predicted_decay_per_orbit'] == pytest.approx(40.0)
    # at phi = 5 deg the quadratic terms add to the nominal 40.03 N pull
    assert -100.0 < result['tension_N'] < -40.0
    assert result['tension_clamped'] is False


def test_simulate_default_case_meets_the_issue_targets(capsys):
    """Default case: 10 deg -> under 1.5 deg in 40 orbits, tension within 5..100 N."""
    code, out, _ = run(capsys, 'simulate', '--params-file', str(CONFIG / 'default.yaml'),
                       '--orbits', '40', '--json')
    assert code == 0
    s = json.loads(out)
    for key in ('lambda', 'predicted_decay_per_orbit', 'fitted_decay_per_orbit',
                'initial_amplitude_deg', 'final_amplitude_deg', 'tension_min_N',
                'tension_max_N', 'clamped_fraction'):
        assert key in s
    assert s['initial_amplitude_deg'] == pytest.approx(10.0, abs=1e-3)
    assert s['final_amplitude_deg'] < 1.5
    assert 5.0 <= s['tension_min_N'] and s['tension_max_N'] <= 100.0
    assert s['clamped_fraction'] == 0.0
    assert s['fitted_decay_per_orbit'] == pytest.approx(s['predicted_decay_per_orbit'],
                                                        rel=0.05)


def test_linear_baseline_barely_damps(capsys):
    code, out, err = run(capsys, 'simulate', '--params-file', str(CONFIG / 'linear.yaml'),
                         '--orbits', '40', '--json')
    assert code == 0, err
    assert json.loads(out)['final_amplitude_deg'] > 9.0


@pytest.mark.parametrize('ament_prefix', ['unset', 'installed'])
def test_runs_without_a_sourced_workspace(capsys, monkeypatch, tmp_path, ament_prefix):
    """Straight from a venv (AMENT_PREFIX_PATH unset) the tools find the installed default
    config and the message definitions a bag needs, as they do with the variable set."""
    if ament_prefix == 'unset':
        monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    code, out, _ = run(capsys, 'law', '--json')
    assert code == 0
    default = json.loads(out)
    _, out, _ = run(capsys, 'law', '--json', '--params-file', str(CONFIG / 'default.yaml'))
    assert default == json.loads(out)
    code, out, err = run(capsys, 'simulate', '--orbits', '0.01', '--bag', str(tmp_path / 'b'))
    assert code == 0, err
    assert (tmp_path / 'b' / 'metadata.yaml').is_file()
