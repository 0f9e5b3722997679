"""Params files: the loader the offline tools share with the nodes' rules (no rclpy)."""
import math
from pathlib import Path

import pytest

from tether_controller.params import load_controller_config
from tether_sim.params import load_plant_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def write(tmp_path, text):
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    return path


def test_default_files_load():
    plant = load_plant_config(CONFIG / 'default.yaml')
    assert plant.system.nominal_length == 20_000.0
    assert plant.initial_offset[0] == pytest.approx(math.radians(10.0))
    assert load_controller_config(CONFIG / 'default.yaml').decay_per_orbit == 40.0
    assert load_controller_config(CONFIG / 'linear.yaml').law == 'linear'


def test_integers_are_accepted_for_floats_and_exponents_without_dot(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    subsatellite_mass: 400\n'
                           '    gravitational_parameter: 3.986004418e14\n'
                           'tether_plant:\n  ros__parameters:\n'
                           '    initial_offset: [0, 0, 0, 0, 5, 0]\n')  # all int: rcl's rule
    plant = load_plant_config(path)
    assert plant.system.subsatellite_mass == 400.0
    assert isinstance(plant.system.subsatellite_mass, float)
    assert plant.system.gravitational_parameter == 3.986004418e14
    assert plant.initial_offset == (0.0, 0.0, 0.0, 0.0, 5.0, 0.0)
    assert all(isinstance(v, float) for v in plant.initial_offset)


# The refusals of bad files are the catalogue in test_bad_input.py (through the CLI).


def test_controller_section_is_checked_for_unknown_names(tmp_path):
    path = write(tmp_path, 'tether_controller:\n  ros__parameters:\n    nbar: 1.0\n')
    with pytest.raises(ValueError, match='node tether_controller: unknown parameter.*nbar'):
        load_controller_config(path)
    # the plant does not see the controller's section
    assert load_plant_config(path).mode == 'lockstep'
