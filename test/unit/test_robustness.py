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


PUMP = CONFIG.parent / 'pump.yaml'


def test_model_error_rows_perturb_only_the_plant_and_refuse_a_plant_inside_the_earth():
    import pytest

    from tether_hil.analysis.robustness import MODEL_CONSTANTS, cases, plant_for
    from tether_rig.errors import ConfigError
    from tether_sim.params import load_plant_config

    config = load_plant_config(CONFIG)
    assert all(not c.truth for c in cases(config))
    errors = [c for c in cases(config, model_errors=True) if c.truth]
    assert [next(iter(c.truth)) for c in errors] == [
        name for name, *_ in MODEL_CONSTANTS for _ in (-1, 1)]
    for case in errors:
        (name, value), = case.truth.items()
        assert abs(value / getattr(config.system, name) - 1.0) == pytest.approx(0.1)
        assert case.changes == {}
        if case.name.startswith('model error: r0 -10%'):
            with pytest.raises(ConfigError, match="Earth's equatorial radius"):
                plant_for(config, case)
        else:
            plant = plant_for(config, case)
            assert getattr(plant.system, name) == value
            assert plant.faults == config.faults.__class__(seed=1)
    assert errors[0].name == 'model error: m -10% in the plant (450 kg)'


def test_rate_limit_rows_come_without_a_lag():
    from tether_hil.analysis.robustness import cases
    from tether_sim.params import load_plant_config

    alone = [c for c in cases(load_plant_config(CONFIG)) if c.name.startswith('rate limit')]
    assert [c.changes for c in alone] == [{'actuator_rate_limit': 2.0},
                                          {'actuator_rate_limit': 0.5}]


def test_a_model_error_row_is_the_run_of_a_params_file_split(capsys, tmp_path):
    """robustness --model-error --optimal: each row in the plant's truth, the law designed
    on the nominal values, the m +10 % row the same run as a params file whose plant section
    sets subsatellite_mass; the box over the bound in JSON and in the table."""
    import json
    import math

    import pytest

    assert main(['robustness', '--params-file', str(PUMP), '--orbits', '0.1',
                 '--target-deg', '1', '--model-error', '--optimal', '0.932', '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['optimal_orbits'] == 0.932
    rows = {r['case']: r for r in result['rows']}
    assert len(rows) == 26
    refused = rows['model error: r0 -10% in the plant (6010.3 km)']
    assert "Earth's equatorial radius" in refused['refused']
    assert refused['final_amplitude_deg'] is None  # not a number: not run
    heavy = rows['model error: m +10% in the plant (550 kg)']
    nominal = rows['no fault']
    assert heavy['refused'] == '' and heavy['final_amplitude_deg'] != \
        nominal['final_amplitude_deg']
    split = tmp_path / 'split.yaml'
    split.write_text(PUMP.read_text() + '\n/**/tether_plant:\n  ros__parameters:\n'
                     '    subsatellite_mass: 550.0\n')
    assert main(['simulate', '--params-file', str(split), '--orbits', '0.1', '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['model_error'] == {'subsatellite_mass': pytest.approx(0.1)}
    assert heavy['final_amplitude_deg'] == summary['final_amplitude_deg']
    assert heavy['orbits_to_box'] == summary['orbits_to_target']
    for r in rows.values():
        box = r['orbits_to_box']
        assert r['ratio_to_optimal'] == (None if box is None else box / 0.932)
    assert math.isfinite(rows['rate limit 2 N/s (no lag)']['final_amplitude_deg'])


def test_the_table_gives_the_box_over_the_bound_and_names_a_case_not_run():
    from tether_hil.analysis.robustness import Row, markdown, refused_row

    reached = Row('no fault', True, 300.0, 1.0, True, 0.01, 1.0, 1.1, 10.0, 0.8, 5.0, 100.0,
                  0.05, orbits_to_box=1.398)
    text = markdown([reached, refused_row('model error: r0 -10%', 'inside the Earth')], 10.0,
                    1.0, 'p.yaml', bound=0.932, model_errors=True)
    assert '--orbits 10 --target-deg 1 --model-error --optimal 0.932`' in text
    assert '| box [orbits] (x the bound 0.932; target <= 1.5x) |' in text
    lines = text.splitlines()
    assert '| 1.398 (1.50x) |' in lines[-2]
    assert lines[-1] == '| model error: r0 -10% | not run: inside the Earth |' + ' - |' * 8
    assert lines[-4].count(' | ') == lines[-2].count(' | ') == lines[-1].count(' | ')


def test_a_held_angle_with_the_length_off_station_is_not_called_in_plane_lost():
    from tether_hil.analysis.robustness import Row, markdown

    off = Row('model error: m +10% in the plant (550 kg)', False, None, None, False, 0.05,
              2734.0, None, 10.0, 1.49, 29.1, 66.3, 0.0)
    lost = Row('actuator lag tau = 300 s', False, None, None, False, 159.0, 1.5e7, None,
               10.0, 0.4, 10.2, 100.0, 0.98)
    lines = markdown([off, lost], 40.0, 2.0, 'p.yaml').splitlines()
    assert lines[-2].startswith('| model error: m +10% in the plant (550 kg) | no, off station '
                                '(\\|l - l*\\| > 5% l*) | - | - | - | never | ')
    assert lines[-1].startswith('| actuator lag tau = 300 s | no, in-plane lost | - | ')
