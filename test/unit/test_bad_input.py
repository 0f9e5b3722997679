"""The bad-input catalogue of issue 7, end to end through ``tether-hil`` (no rclpy).

Each case: exit status 2, stdout empty, one stderr line ``tether-hil: error: ...`` naming
the parameter (or file), the value and the rule, and nothing written. Parameter cases run
``simulate --bag``, which loads the plant and the controller as the nodes do; the nodes'
own refusals are in ``test/ros/test_plant_params.py`` and ``test/ros/test_controller.py``,
the bag reader's details in ``test_bag.py``.
"""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from mcap.writer import Writer

from tether_hil import bag
from tether_hil.cli import main

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
SHARED, PLANT, CONTROLLER = '/**', 'tether_plant', 'tether_controller'


def section(name: str, body: str) -> str:
    lines = ''.join(f'    {line}\n' for line in body.splitlines())
    return f'{name}:\n  ros__parameters:\n{lines}'


# case id -> (params file text (None: no file), expected message, a regular expression)
PARAMS_CASES = {
    'missing file': (None, r'absent\.yaml.*cannot read it'),
    'unreadable (a directory)': ('<dir>', r'cannot read it \(Is a directory\)'),
    'yaml syntax': (section(SHARED, 'orbit_radius: [1, 2'),
                    "YAML syntax error at line 4, column 1: (did not find )?expected ',' or ']'"),
    'not a mapping': ('- 1\n- 2\n', 'expected a mapping of node sections at line 1'),
    'unknown section': (section('tether_plnt', 'mode: lockstep'),
                        "unknown section 'tether_plnt'"),
    'missing ros__parameters': ('/**:\n  orbit_radius: 1.0\n', 'ros__parameters'),
    'unknown parameter': (section(SHARED, 'orbit_raduis: 7.0e6'),
                          r"absent\.yaml', line 3: node tether_plant: unknown parameter.*"
                          r'orbit_raduis; did you mean orbit_radius\?$'),
    'unknown fault parameter': (section(PLANT, 'sensor_noise: [0.1]'),
                                r"absent\.yaml', line 3: node tether_plant: unknown "
                                r'parameter.*sensor_noise'),
    'unknown controller parameter': (section(CONTROLLER, 'nbar: 1.0'),
                                     r'line 3: node tether_controller: unknown parameter.*'
                                     'nbar; did you mean n_bar'),
    'wrong type': (section(SHARED, 'subsatellite_mass: heavy'),
                   r"absent\.yaml', line 3: subsatellite_mass = 'heavy': must be a number"),
    'bool for float': (section(SHARED, 'subsatellite_mass: true'),
                       'subsatellite_mass = True: must be a number'),
    'float for int': (section(PLANT, 'command_delay_periods: 1.5'),
                      'command_delay_periods = 1.5: must be an integer'),
    'string for string array': (section(PLANT, 'scheduled_faults: controller_silent 1 2'),
                                'scheduled_faults = .*must be a list of strings'),
    'mixed list (rcl refuses it)': (section(PLANT, 'initial_offset: [0.1, 0, 0, 0, 0, 0]'),
                                    r'tether_plant.initial_offset = .* mixes float and int'),
    'short offset': (section(PLANT, 'initial_offset: [0.1, 0.0]'), 'needs 6 numbers'),
    'offset to the singular phi': (section(PLANT, 'initial_offset: [1.6, 0.0, 0.0, 0.0, 0.0, '
                                                  '0.0]'),
                                   r'initial state \(equilibrium \+ initial_offset\): \|phi\| = '
                                   '91.673 deg reaches the singular limit'),
    'zero period': (section(SHARED, 'control_period: 0'), 'control_period = 0.0: must be > 0'),
    'bad mode': (section(PLANT, 'mode: fast'), "mode = 'fast': must be one of"),
    'negative timeout': (section(PLANT, 'lockstep_timeout: -1.0'),
                         'lockstep_timeout = -1.0: must be >= 0'),
    'nan length': (section(SHARED, 'nominal_length: .nan'),
                   'nominal_length = nan: must be a finite number'),
    'inf bias': (section(PLANT, 'sensor_bias: [.inf, 0.0, 0.0, 0.0, 0.0, 0.0]'),
                 r'sensor_bias\[phi\] = inf: must be a finite number'),
    'negative noise': (section(PLANT, 'sensor_noise_std: [0.0, 0.0, -0.1, 0.0, 0.0, 0.0]'),
                       r'sensor_noise_std\[theta\] = -0.1: must be >= 0'),
    'drop probability 1': (section(PLANT, 'command_drop_probability: 1.0'),
                           r'command_drop_probability = 1.0: must be in \[0, 1\)'),
    'negative lag': (section(PLANT, 'actuator_time_constant: -5.0'),
                     'actuator_time_constant = -5.0: must be >= 0'),
    'negative seed': (section(PLANT, 'fault_seed: -1'), 'fault_seed = -1: must be an integer'),
    'unknown scheduled fault': (section(PLANT, 'scheduled_faults: ["reel_jam 1 2"]'),
                                r"scheduled_faults\[0\] = 'reel_jam 1 2': expected "
                                r"'controller_silent t_start t_end' or 'tension_stuck T"),
    'scheduled fault arity': (section(PLANT, 'scheduled_faults: ["tension_stuck 300 400"]'),
                              r"scheduled_faults\[0\] = 'tension_stuck 300 400': expected"),
    'scheduled fault not numbers': (section(PLANT,
                                            'scheduled_faults: ["controller_silent a 2"]'),
                                    'a, 2 must be numbers'),
    'scheduled fault window': (section(PLANT, 'scheduled_faults: ["controller_silent 9 3"]'),
                               'needs 0 <= t_start < t_end'),
    'scheduled faults overlap': (section(PLANT, 'scheduled_faults: ["tension_stuck -30 0 100",'
                                         ' "tension_stuck -60 50 150"]'),
                                 "'tension_stuck -30 0 100' and 'tension_stuck -60 50 150' "
                                 'overlap'),
    'stuck outside the band': (section(PLANT, 'scheduled_faults: ["tension_stuck -300 0 9"]'),
                               r'-T = 300 N is outside the tension band \[5, 100\] N'),
    'l* >= r0': (section(SHARED, 'nominal_length: 7.0e6'),
                 'nominal_length = 7000000.0: must be < orbit_radius'),
    'negative mass': (section(SHARED, 'subsatellite_mass: -5.0'),
                      'subsatellite_mass = -5.0: must be a finite number > 0'),
    'negative radius': (section(SHARED, 'orbit_radius: -1.0'), 'orbit_radius = -1.0'),
    'unknown equilibrium': (section(SHARED, 'equilibrium: sideways'),
                            "equilibrium = 'sideways'"),
    'pushing tether': (section(SHARED, 'tension_min: -1.0'), 'tension_min = -1.0: must be >= 0'),
    'band misses nominal': (section(SHARED, 'tension_max: 20.0'),
                            r'tension limits \[5.0, 20.0\] N cannot hold the nominal tension'),
    'non-Hurwitz gains': (section(CONTROLLER, 'k1: 0.0\nk2: 0.0\nk3: 0.0\nk4: 0.0'),
                          'not Hurwitz'),
    'positive pole': (section(CONTROLLER, 'closed_loop_poles: [-1.0, -1.5, -2.0, 0.5]'),
                      r'closed_loop_poles\[3\] = 0.5: must be < 0'),
    'lambda >= 0 (n_bar sign)': (section(CONTROLLER, 'n_bar: -1.0e5'), 'needs n_bar >'),
    'lambda >= 0 (decay sign)': (section(CONTROLLER, 'decay_per_orbit: -40.0'),
                                 'decay_per_orbit = -40.0: must be > 0'),
    'partial gains': (section(CONTROLLER, 'k1: 1.0\nk2: 2.0'), 'k3, k4 missing'),
}


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code: int, out: str, err: str, message: str, status: int = 2) -> None:
    assert code == status, err
    assert out == ''
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('tether-hil: error: '), err
    assert re.search(message, lines[0]), lines[0]


@pytest.mark.parametrize('case', PARAMS_CASES)
def test_bad_parameters_are_refused_before_anything_is_written(capsys, tmp_path, case):
    text, message = PARAMS_CASES[case]
    path = tmp_path / 'absent.yaml'
    if text == '<dir>':
        path.mkdir()
    elif text is not None:
        path.write_text(text)
    out_bag = tmp_path / 'out'
    code, out, err = run(capsys, 'simulate', '--params-file', str(path), '--orbits', '0.01',
                         '--bag', str(out_bag))
    assert_refused(code, out, err, message)
    assert not out_bag.exists()


def test_initial_offset_outside_the_domain_warns_with_the_reason(capsys, tmp_path):
    path = tmp_path / 'far.yaml'
    path.write_text(CONFIG.read_text().replace('[0.17453292519943295,', '[0.35,'))
    code, out, err = run(capsys, 'simulate', '--params-file', str(path), '--orbits', '0.2')
    assert code == 0 and 'final_amplitude_deg' in out
    warnings = [line for line in err.splitlines() if line.startswith('tether-hil: warning: ')]
    assert len(warnings) == 2, err
    assert 'initial_offset: the law asks for -T = 145.8 N' in warnings[0]
    assert 'outside the band [5, 100] N' in warnings[0]
    assert re.search(r'amplitude of 20.1 deg the law asks for -T in \[-97.97, 145.8\] N on '
                     r'19.5% of the steps of the first 1 orbit.*the law saturates', warnings[1])
    code, _, err = run(capsys, 'simulate', '--params-file', str(CONFIG), '--orbits', '0.2')
    assert code == 0 and 'warning' not in err  # the default 10 deg is inside


def write_bag(directory: Path) -> Path:
    """A small valid bag (raw bytes as payloads: refusals come before any decoding)."""
    topic = bag.TopicSpec('/tether/state', 'sensor_msgs/msg/JointState', 'float64 x',
                          bag.qos_yaml([bag.QosProfile('reliable', 'volatile', 'keep_last',
                                                       10)]))
    with bag.BagWriter(directory, [topic], metadata={}) as writer:
        for k in range(200):
            writer.write('/tether/state', bytes(64), k)
    return directory


def truncated(d: Path) -> None:
    mcap = next(d.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])


def corrupt(d: Path) -> None:
    next(d.glob('*.mcap')).write_bytes(b'not an mcap file at all' * 10)


def other_profile(d: Path) -> None:
    with open(next(d.glob('*.mcap')), 'wb') as f:
        writer = Writer(f)
        writer.start(profile='ros1', library='test')
        writer.finish()


BAG_CASES = {  # damage, message, exit status (1: damaged, 2: not a bag)
    'truncated': (truncated, r'truncated: run tether-hil bag recover', 1),
    'corrupt': (corrupt, 'not an MCAP file', 2),
    'other profile': (other_profile, "profile 'ros1', expected 'ros2'", 2),
    'no metadata.yaml': (lambda d: (d / 'metadata.yaml').unlink(), 'no metadata.yaml', 2),
}


@pytest.mark.parametrize('case', BAG_CASES)
def test_damaged_bags_are_refused(capsys, tmp_path, case):
    damage, message, status = BAG_CASES[case]
    damage(write_bag(tmp_path / 'b'))
    before = {p.name: p.read_bytes() for p in (tmp_path / 'b').iterdir()}
    for command in ('check', 'info'):
        assert_refused(*run(capsys, 'bag', command, str(tmp_path / 'b')), message, status)
    assert {p.name: p.read_bytes() for p in (tmp_path / 'b').iterdir()} == before


def test_bag_of_an_incompatible_version_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(bag.format, 'VERSION', '9.0.0')
    write_bag(tmp_path / 'b')
    monkeypatch.undo()
    assert_refused(*run(capsys, 'bag', 'check', str(tmp_path / 'b')),
                   'written by tether_hil 9.0.0, which this tether_hil .* cannot read')


def test_existing_bag_path_is_refused_unless_overwrite(capsys, tmp_path):
    target = write_bag(tmp_path / 'b')
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    code, out, err = run(capsys, 'simulate', '--params-file', str(CONFIG), '--orbits', '0.01',
                         '--bag', str(target))
    assert_refused(code, out, err, f'bag directory {target} exists and is not empty; pass '
                   '--overwrite to replace it')
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    (target / 'notes.txt').write_text('mine')
    code, out, err = run(capsys, 'simulate', '--params-file', str(CONFIG), '--orbits', '0.01',
                         '--bag', str(target), '--overwrite')
    assert_refused(code, out, err, r'holds files that are not part of a bag \(notes.txt\)')
    shutil.rmtree(target)
    target.write_text('a file')
    assert_refused(*run(capsys, 'simulate', '--params-file', str(CONFIG), '--orbits', '0.01',
                        '--bag', str(target)), 'exists and is not a directory')
