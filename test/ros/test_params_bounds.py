"""Every bounded quantity has a bound, with its reason (issue 13, Deliver 3; the params-side
crash catalogue).

Each case is a params file that once crashed a tool or the plant node (OverflowError,
MemoryError, a 243 GiB allocation, a step of hours). Both must refuse it before any work:
``tether-hil simulate`` with exit status 2 and one line ``tether-hil: error: ...`` and no
bag written, the plant node with exit status 2 and one ERROR line, neither a traceback.
The parser's own bounds (file size, depth, /dev/zero, brackets, aliases) are in
``test_params_agree.py``.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from tether_hil.cli import main

RIG = (Path(__file__).with_name('rig.yaml')).read_text()
EXIT_TIMEOUT_S = 30.0


def shared(old: str, new: str) -> str:
    assert old in RIG
    return RIG.replace(old, new)


def plant(body: str) -> str:
    return RIG + 'tether_plant:\n  ros__parameters:\n    ' + body + '\n'


# case id -> (params file text, the message, a regular expression)
BOUND_CASES = {
    'orbit_radius 1e300': (shared('orbit_radius: 6678137.0', 'orbit_radius: 1.0e300'),
                           r"orbit_radius = 1e\+300 m: must be <= 1.5e\+09 m \(Earth's Hill "
                           'sphere'),
    'orbit_radius 401 digits': (shared('6678137.0', '1' * 401),
                                r"orbit_radius = '1111.*\(403 characters\): must be a number"),
    'orbit inside Earth': (shared('orbit_radius: 6678137.0', 'orbit_radius: 6.0e6'),
                           "orbit_radius = 6000000.0 m: must exceed Earth's equatorial radius"),
    'inward subsatellite inside Earth': (
        shared('equilibrium: outward', 'equilibrium: inward').replace(
            'nominal_length: 20000.0', 'nominal_length: 400000.0'),
        r'orbit_radius - nominal_length .* = 6278137.0 m: must exceed'),
    'sensor_quantum 1e-305': (plant('sensor_quantum: [0.0, 0.0, 0.0, 0.0, 1.0e-305, 0.0]'),
                              r'sensor_quantum\[length\] = 1e-305: must be 0 \(none\) or >= '
                              r'1e-09 \(x / q must not overflow\)'),
    'sensor_bias 1e300': (plant('sensor_bias: [1.0e300, 0.0, 0.0, 0.0, 0.0, 0.0]'),
                          r'sensor_bias\[phi\] = 1e\+300: must be within \+-1e\+12'),
    'command_delay_periods 1e11': (plant('command_delay_periods: 1e11'),
                                   'command_delay_periods = 100000000000.0: must be an '
                                   'integer'),
    'command_delay_periods 10^11': (plant('command_delay_periods: 100000000000'),
                                    r'command_delay_periods = 100000000000: must be an integer '
                                    r'in \[0, 100000\] \(the delay line keeps one command per '
                                    'period in memory\\)'),
    'control_period 1e-6': (shared('control_period: 5.0', 'control_period: 1.0e-6'),
                            r'control_period = 1e-06 s: must be >= 0.001 s \(the realtime loop'),
    'control_period 1e9': (shared('control_period: 5.0', 'control_period: 1.0e9'),
                           r'control_period = 1000000000.0 s: must be <= one orbit period '
                           r'\(5431.\d+ s\)'),
    'time_scale 1e-300': (shared('control_period: 5.0',
                                 'control_period: 5.0\n    time_scale: 1.0e-300'),
                          r'control_period / time_scale = 5e\+300 s must be in '
                          r'\[0.0001, 1e\+06\]'),
    'command_timeout 1e300': (plant('command_timeout: 1.0e300'),
                              r'command_timeout = 1e\+300 s: must be <= 9.2e\+09 s'),
    'fault_seed 2^64': (plant('fault_seed: 18446744073709551616'),
                        'fault_seed = 1.8446744073709552e\\+19: must be an integer'),
    'scheduled fault in 1e300 s': (plant('scheduled_faults: ["controller_silent 0 1e300"]'),
                                   r'controller_silent until 1e\+300 s: must end by 9.2e\+09 s'),
}


@pytest.mark.parametrize('case', BOUND_CASES)
def test_out_of_bound_parameter_is_refused_by_tool_and_plant(case, start_node, tmp_path,
                                                             capsys):
    text, message = BOUND_CASES[case]
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    out_bag = tmp_path / 'bag'
    code = main(['simulate', '--params-file', str(path), '--orbits', '0.1',
                 '--bag', str(out_bag)])
    out, err = capsys.readouterr()
    assert code == 2 and out == '' and not out_bag.exists(), err
    assert len(err.splitlines()) == 1 and err.startswith('tether-hil: error: '), err
    assert re.search(message, err), err
    node = start_node('plant', path)
    assert node.wait(EXIT_TIMEOUT_S) == 2, node.output()
    errors = [line for line in node.output().splitlines() if '[ERROR]' in line]
    assert len(errors) == 1 and re.search(message, errors[0]), node.output()
    assert 'Traceback' not in node.output()
