"""A model error: the plant's section overrides a physics constant, so the plant integrates
its truth while the controller's law is designed on the shared (nominal) values; simulate
says so and bag check replays each node with its own values (no rclpy)."""
import json
from pathlib import Path

import pytest

from tether_controller.law import derive
from tether_controller.params import load_controller_config
from tether_hil.cli import main
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import summarize
from tether_rig.errors import ConfigError
from tether_sim.model import model_error, model_error_text
from tether_sim.params import load_plant_config

DEFAULT = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'


def split_file(tmp_path: Path, **plant: object) -> Path:
    """config/default.yaml with ``plant`` set in a second tether_plant section (rcl
    merges a repeated section, the later value winning)."""
    lines = ''.join(f'    {name}: {value}\n' for name, value in plant.items())
    path = tmp_path / 'split.yaml'
    path.write_text(DEFAULT.read_text() + '\n/**/tether_plant:\n  ros__parameters:\n' + lines)
    return path


def test_a_plant_section_gives_simulate_a_truth_other_than_the_laws_model(tmp_path):
    params = split_file(tmp_path, subsatellite_mass=550.0)
    plant, law = load_plant_config(params), derive(load_controller_config(params))
    assert plant.system.subsatellite_mass == 550.0
    assert law.system.subsatellite_mass == 500.0
    traj = simulate(plant, law, steps_for_orbits(plant, 0.3))
    assert traj.truth == plant.system
    # the law commands its model's nominal tension: the heavier truth is pulled less
    nominal = load_plant_config(DEFAULT)
    same = simulate(nominal, derive(load_controller_config(DEFAULT)),
                    steps_for_orbits(nominal, 0.3))
    assert same.truth is None
    assert traj.commanded[0] == same.commanded[0]
    assert abs(traj.states[-1] - same.states[-1]).max() > 1.0  # [m] of length at least
    assert summarize(traj, law)['model_error'] == {
        'subsatellite_mass': pytest.approx(0.1, rel=1e-12)}
    assert summarize(same, derive(load_controller_config(DEFAULT)))['model_error'] is None


def test_simulate_names_the_model_error(capsys, tmp_path):
    params = split_file(tmp_path, subsatellite_mass=550.0, nominal_length=18000.0)
    assert main(['simulate', '--params-file', str(params), '--orbits', '0.2', '--json']) == 0
    error = json.loads(capsys.readouterr().out)['model_error']
    assert error == {'subsatellite_mass': pytest.approx(0.1), 'nominal_length':
                     pytest.approx(-0.1)}
    assert main(['simulate', '--params-file', str(params), '--orbits', '0.2']) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert "model error: the plant's truth has subsatellite_mass +10%, nominal_length -10%" \
        in head


def test_a_split_equilibrium_is_refused_as_no_model_error(capsys, tmp_path):
    inward = load_plant_config(split_file(tmp_path, equilibrium='inward')).system
    with pytest.raises(ConfigError, match='equilibrium'):
        model_error(inward, load_plant_config(DEFAULT).system)
    code = main(['simulate', '--params-file', str(split_file(tmp_path, equilibrium='inward')),
                 '--orbits', '0.2'])
    assert code == 2
    assert 'must share it' in capsys.readouterr().err


def test_model_error_text_names_each_constant_in_percent():
    assert model_error_text({'subsatellite_mass': 0.1 + 1e-16, 'orbit_radius': -0.05}) == \
        'subsatellite_mass +10%, orbit_radius -5%'


def test_bag_check_replays_each_node_with_its_own_values_and_skips_the_decay(
        capsys, tmp_path):
    """The bag records the plant's truth and the controller's model: the plant replay
    re-integrates the heavier plant started at its own l*, the controller replay the
    nominal law, both bit for bit, and the decay check, whose prediction is the model's, is
    skipped naming why."""
    params = split_file(tmp_path, subsatellite_mass=550.0, nominal_length=21000.0)
    bag = tmp_path / 'bag'
    assert main(['simulate', '--params-file', str(params), '--orbits', '2.2', '--bag',
                 str(bag)]) == 0
    capsys.readouterr()
    assert main(['bag', 'check', str(bag)]) == 0
    out = capsys.readouterr().out
    lines = {line.split(':')[0]: line for line in out.splitlines() if ':' in line}
    assert lines['PASS plant replay'].endswith('worst deviation 0 of scale')
    assert 'bit for bit' in lines['PASS controller replay']
    assert lines['SKIP decay'].endswith(
        "model error: the plant's truth has subsatellite_mass +10%, nominal_length +5% of the "
        "controller's model, the system its prediction is for")
    assert 'PASS initial offset' in out  # the plant's own equilibrium, at its l*
    assert ' 0 failed' in out
