"""The tools read a params file as the nodes do (issue 11, "Parser agreement with rcl").

Each case goes to a real node (rcl's ``rcl_yaml_param_parser`` reads ``--params-file``)
and to a tool in this process (``tether-hil law`` for the controller, ``simulate`` for
the plant): both accept it with the same values, or both refuse it with exit status 2 and
one line, never a traceback.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from tether_hil.cli import main
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE
from tether_hil.rig.node_params import NODE_SPECS
from tether_rig.params import MAX_DEPTH, MAX_FILE_BYTES, node_values, read_params_file, resolve

RIG = (Path(__file__).with_name('rig.yaml')).read_text()
UP_TIMEOUT_S = 30.0  # start-up to the first diagnostics on a loaded machine
EXIT_TIMEOUT_S = 30.0
ACCEPT, REFUSE = 'accept', 'refuse'
NODES = {'plant': PLANT_NODE, 'controller': CONTROLLER_NODE}


def plant(body: str) -> str:
    return RIG + 'tether_plant:\n  ros__parameters:\n' + body


def controller(body: str) -> str:
    return RIG + 'tether_controller:\n  ros__parameters:\n' + body


def alias_bomb(levels: int = 9, width: int = 9) -> str:
    """``levels`` lists each holding ``width`` aliases of the previous: width^levels items."""
    lines = ['    a0: &a0 [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]']
    lines += [f'    a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * width) + ']'
              for i in range(1, levels)]
    return plant('\n'.join(lines) + '\n')


# case id -> (node, file text or a path, expected verdict)
CASES = {
    'repeated section: merged, later key wins':
        ('controller', controller('    decay_per_orbit: 100.0\n    m_bar: 1.0\n')
         + 'tether_controller:\n  ros__parameters:\n    decay_per_orbit: 60.0\n', ACCEPT),
    'alias': ('plant', RIG.replace('control_period: 5.0', 'control_period: &p 5.0')
              + 'tether_plant:\n  ros__parameters:\n    command_timeout: *p\n', REFUSE),
    'anchor alone': ('plant', RIG.replace('control_period: 5.0', 'control_period: &p 5.0'),
                     ACCEPT),
    'merge key': ('controller', RIG + 'base: &b\n  ros__parameters:\n    m_bar: 1.0\n'
                  'tether_controller:\n  <<: *b\n', REFUSE),
    'alias bomb': ('plant', alias_bomb(), REFUSE),
    'leading slash': ('plant', RIG + '/tether_plant:\n  ros__parameters:\n'
                      '    fault_seed: 7\n', ACCEPT),
    'a later /* beats the node section (file order)':  # (a second /** merges into the
        ('plant', plant('    subsatellite_mass: 400.0\n') + '/*:\n  ros__parameters:\n'
         '    subsatellite_mass: 450.0\n', ACCEPT),  # first, at its place)
    'a /*/ section does not reach the root node': ('plant', RIG + '/*/tether_plant:\n'
                                                   '  ros__parameters:\n    fault_seed: 7\n',
                                                   ACCEPT),
    'underscores in a number': ('plant', RIG.replace('6678137.0', '6_678_137.0'), REFUSE),
    'fault_seed 1e30': ('plant', plant('    fault_seed: 1e30\n'), REFUSE),
    'fault_seed 0x10 (strtol)': ('plant', plant('    fault_seed: 0x10\n'), ACCEPT),
    'use_sim_time and qos_overrides':
        ('plant', RIG.replace('  ros__parameters:\n', '  ros__parameters:\n'
                              '    use_sim_time: true\n    qos_overrides:\n      /clock:\n'
                              '        publisher:\n          depth: 10\n', 1), ACCEPT),
    'null means unset': ('controller', controller('    k1: null\n    n_bar: ~\n'
                                                  '    rupp_a: null\n'), ACCEPT),
    'empty list means unset': ('controller', RIG.replace('[-1.0, -1.5, -2.0, -2.5]', '[]'),
                               ACCEPT),
    'file size bound': ('plant', RIG + '#' * MAX_FILE_BYTES + '\n', REFUSE),
    'nesting depth bound':
        ('plant', plant(''.join(f'{"  " * (i + 2)}n{i}:\n' for i in range(MAX_DEPTH))
                        + '  ' * (MAX_DEPTH + 2) + 'x: 1.0\n'), REFUSE),
    '/dev/zero': ('plant', Path('/dev/zero'), REFUSE),
    '20,000 nested brackets': ('plant', '[' * 20_000 + ']' * 20_000 + '\n', REFUSE),
    'integer parameter name': ('plant', plant('    5: 1.0\n'), REFUSE),
    '401-digit integer': ('plant', RIG.replace('6678137.0', '1' * 401), REFUSE),
}


def node_parameters(driver, node: str) -> dict:
    """Every rig parameter of the running ``node``, through its GetParameters service."""
    return driver.get_parameters(node, [s.name for s in NODE_SPECS[node]], UP_TIMEOUT_S)


def tool_verdict(capsys, which: str, path: Path) -> str:
    argv = ['law'] if which == 'controller' else ['simulate', '--orbits', '0.01']
    code = main(argv + ['--params-file', str(path)])
    out, err = capsys.readouterr()
    if code == 0:
        return ACCEPT
    assert code == 2, err
    assert out == '' and len(err.splitlines()) == 1 and 'Traceback' not in err, err
    return REFUSE


@pytest.mark.parametrize('case', CASES)
def test_node_and_tool_read_the_file_alike(case, driver, start_node, tmp_path, capsys):
    which, text, expected = CASES[case]
    if isinstance(text, Path):
        path = text
    else:
        path = tmp_path / 'params.yaml'
        path.write_text(text)
    assert tool_verdict(capsys, which, path) == expected
    node = NODES[which]
    process = start_node(which, path)
    if expected == REFUSE:
        assert process.wait(EXIT_TIMEOUT_S) == 2, process.output()
        assert 'Traceback' not in process.output()
        return
    driver.status(node, lambda *_: True, UP_TIMEOUT_S, 'any status (past validation)')
    assert process.running(), process.output()
    fetched = resolve(NODE_SPECS[node], node_parameters(driver, node), f'node {node}')
    assert fetched == node_values(read_params_file(path), node, NODE_SPECS[node])
