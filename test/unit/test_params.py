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


BAD_FILES = {
    'missing file': (None, 'cannot read it'),
    'yaml syntax': ('/**:\n  ros__parameters:\n    orbit_radius: [1, 2\n', 'YAML syntax error'),
    'not a mapping': ('- 1\n- 2\n', 'expected a mapping'),
    'unknown section': ('tether_plnt:\n  ros__parameters:\n    mode: lockstep\n',
                        "unknown section 'tether_plnt'"),
    'missing ros__parameters': ('/**:\n  orbit_radius: 1.0\n', 'ros__parameters'),
    'unknown parameter': ('/**:\n  ros__parameters:\n    orbit_raduis: 7.0e6\n',
                          'unknown parameter.*orbit_raduis'),
    'wrong type': ('/**:\n  ros__parameters:\n    subsatellite_mass: heavy\n',
                   "subsatellite_mass = 'heavy': must be a number"),
    'bool for float': ('/**:\n  ros__parameters:\n    subsatellite_mass: true\n',
                       'subsatellite_mass = True: must be a number'),
    'negative mass': ('/**:\n  ros__parameters:\n    subsatellite_mass: -5.0\n',
                      'subsatellite_mass = -5.0: must be a finite number > 0'),
    'nan length': ('/**:\n  ros__parameters:\n    nominal_length: .nan\n',
                   'nominal_length = nan'),
    'tether longer than the orbit': ('/**:\n  ros__parameters:\n    nominal_length: 7.0e6\n',
                                     'must be < orbit_radius'),
    'unknown equilibrium': ('/**:\n  ros__parameters:\n    equilibrium: sideways\n',
                            "equilibrium = 'sideways'"),
    'pushing tether': ('/**:\n  ros__parameters:\n    tension_min: -1.0\n',
                       'tension_min = -1.0: must be >= 0'),
    'band misses nominal': ('/**:\n  ros__parameters:\n    tension_max: 20.0\n',
                            'cannot hold the nominal tension'),
    'short offset': ('tether_plant:\n  ros__parameters:\n    initial_offset: [0.1, 0.0]\n',
                     'needs 6 numbers'),
    'bad mode': ('tether_plant:\n  ros__parameters:\n    mode: fast\n', "mode = 'fast'"),
    'zero period': ('/**:\n  ros__parameters:\n    control_period: 0\n',
                    'control_period = 0.0: must be > 0'),
}


@pytest.mark.parametrize('name', BAD_FILES)
def test_bad_plant_files_name_parameter_value_and_rule(tmp_path, name):
    text, message = BAD_FILES[name]
    path = tmp_path / 'absent.yaml' if text is None else write(tmp_path, text)
    with pytest.raises(ValueError, match=message):
        load_plant_config(path)


def test_controller_section_is_checked_for_unknown_names(tmp_path):
    path = write(tmp_path, 'tether_controller:\n  ros__parameters:\n    nbar: 1.0\n')
    with pytest.raises(ValueError, match='node tether_controller: unknown parameter.*nbar'):
        load_controller_config(path)
    # the plant does not see the controller's section
    assert load_plant_config(path).mode == 'lockstep'


def test_partial_gains_are_refused(tmp_path):
    path = write(tmp_path, 'tether_controller:\n  ros__parameters:\n    k1: 1.0\n    k2: 2.0\n')
    with pytest.raises(ValueError, match='k3, k4 missing'):
        load_controller_config(path)
