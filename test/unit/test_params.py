"""Params files: the loader the offline tools share with the nodes' rules (no rclpy)."""
import math
from pathlib import Path

import pytest
import yaml

from tether_controller.params import (CONTROLLER_PARAMS, controller_values,
                                      load_controller_config)
from tether_hil.rig.node_params import NODE_SPECS
from tether_rig.errors import ConfigError
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, SHARED_SECTION
from tether_rig.params import (MAX_FILE_BYTES, SHARED_PARAMS, check_params_file, node_values,
                               params_file_arguments, params_file_text, read_params_file,
                               scalar_value)
from tether_rig.sections import (fully_qualified, matches, node_name, stray_line,
                                 stray_sections)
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


# --- the reader follows rcl (the node side of each case: test/ros/test_params_agree.py) ---

@pytest.mark.parametrize('text, value', [
    ('1', 1), ('-0', 0), ('+5', 5), ('0x10', 16), ('010', 8), ('08', 8.0), ('1.5', 1.5),
    ('5.', 5.0), ('.5', 0.5), ('1e30', 1e30), ('3.986004418e14', 3.986004418e14),
    ('.inf', math.inf), ('-.Inf', -math.inf), ('inf', math.inf), ('0x1p3', 8.0),
    ('99999999999999999999', 1e20), ('yes', True), ('Off', False), ('y', True),
    ('6_678_137.0', '6_678_137.0'), ('1e400', '1e400'), ('1e-400', '1e-400'),
    ('1e-310', '1e-310'), ('1' * 401, '1' * 401), ('null', 'null'), ('0x', '0x'),
])
def test_scalars_are_typed_as_rcl_types_them(text, value):
    typed = scalar_value(text, quoted=False)
    assert typed == value and type(typed) is type(value)
    assert scalar_value(text, quoted=True) == text


def test_nan_is_a_float():
    assert math.isnan(scalar_value('.nan', quoted=False))


def test_repeated_sections_merge_and_section_names_resolve(tmp_path):
    path = write(tmp_path, 'tether_controller:\n  ros__parameters:\n    decay_per_orbit: 40.0\n'
                           '    m_bar: 1.0\n/tether_controller:\n  ros__parameters:\n'
                           '    decay_per_orbit: 100.0\n/*:\n  ros__parameters:\n'
                           '    subsatellite_mass: 400.0\n---\n/**/tether_plant:\n'
                           '  ros__parameters:\n    fault_seed: 3\n')
    assert read_params_file(path) == {  # as written, in file order: what rcl keeps
        'tether_controller': {'decay_per_orbit': 40.0, 'm_bar': 1.0},
        '/tether_controller': {'decay_per_orbit': 100.0},
        '/*': {'subsatellite_mass': 400.0}, '/**/tether_plant': {'fault_seed': 3}}
    sections = read_params_file(path)
    controller = node_values(sections, CONTROLLER_NODE, NODE_SPECS[CONTROLLER_NODE])
    assert (controller['decay_per_orbit'], controller['m_bar']) == (100.0, 1.0)
    plant = node_values(sections, PLANT_NODE, NODE_SPECS[PLANT_NODE])
    assert (plant['fault_seed'], plant['subsatellite_mass']) == (3, 400.0)
    plant = node_values(sections, PLANT_NODE, NODE_SPECS[PLANT_NODE], namespace='/sat1')
    assert (plant['fault_seed'], plant['subsatellite_mass']) == (3, 500.0)  # /*: the root's


def test_sections_reach_nodes_as_rclpy_matches_them():
    """The matches seen with a real node (rclpy 7.1.6, a node started with
    ``-r __ns:=NS --params-file``, one section at a time)."""
    reached = {'/**': {'/', '/sat1', '/sat1/a'}, '/**/tether_plant': {'/', '/sat1', '/sat1/a'},
               'tether_plant': {'/'}, '/tether_plant': {'/'}, '/sat1/tether_plant': {'/sat1'},
               '/*/tether_plant': {'/sat1'}, 'sat1/tether_plant': {'/sat1'}, '/*': {'/'},
               '/sat1/*': {'/sat1'}, '**/tether_plant': {'/', '/sat1', '/sat1/a'},
               '/sat1/**': {'/sat1', '/sat1/a'}, '/**/*': {'/', '/sat1', '/sat1/a'}}
    for section, namespaces in reached.items():
        assert {ns for ns in ('/', '/sat1', '/sat1/a')
                if matches(section, fully_qualified(PLANT_NODE, ns))} == namespaces, section


def test_a_later_section_wins_whatever_it_names(tmp_path):
    """rcl applies the sections that reach a node in file order: a ``/**`` after the node's
    own section wins (rclpy 7.1.6)."""
    path = write(tmp_path, 'tether_plant:\n  ros__parameters:\n    fault_seed: 2\n'
                           '/**:\n  ros__parameters:\n    subsatellite_mass: 400.0\n'
                           '/**/tether_plant:\n  ros__parameters:\n    fault_seed: 5\n')
    assert node_values(read_params_file(path), PLANT_NODE, NODE_SPECS[PLANT_NODE])[
        'fault_seed'] == 5


def test_the_writer_names_node_sections_for_any_namespace():
    text = params_file_text({SHARED_SECTION: {'subsatellite_mass': 400.0},
                             PLANT_NODE: {'fault_seed': 3}})
    assert list(yaml.safe_load(text)) == ['/**', '/**/tether_plant']


def test_a_node_section_in_another_namespace_is_named(tmp_path):
    sections = ['/**', 'tether_plant', '/**/tether_controller']
    assert stray_sections(sections, PLANT_NODE, '/sat1/tether_plant') == ['tether_plant']
    assert stray_sections(sections, PLANT_NODE, '/tether_plant') == []
    assert stray_sections(sections, CONTROLLER_NODE, '/sat1/tether_controller') == []
    assert stray_sections(sections + ['/sat1/tether_plant'], PLANT_NODE,
                          '/sat1/tether_plant') == []
    line = stray_line("params file 'p.yaml'", 'tether_plant', '/sat1/tether_plant')
    assert line == ("params file 'p.yaml': section 'tether_plant' does not reach node "
                    '/sat1/tether_plant (namespace /sat1), which would run without its values; '
                    'name the section /**/tether_plant (any namespace) or /sat1/tether_plant')


def test_null_and_empty_lists_mean_unset(tmp_path):
    path = write(tmp_path, 'tether_controller:\n  ros__parameters:\n    k1: null\n'
                           '    n_bar: ~\n    closed_loop_poles: []\n    m_bar: null\n')
    values = controller_values(path)
    assert values['k1'] is None and values['n_bar'] is None
    assert values['closed_loop_poles'] is None and values['m_bar'] == 0.0
    assert load_controller_config(path).poles == (-1.0, -1.5, -2.0, -2.5)


def test_rclpy_parameters_are_accepted_and_ignored(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    use_sim_time: true\n'
                           '    qos_overrides:\n      /clock:\n        subscription:\n'
                           '          depth: 10\n')
    assert read_params_file(path)['/**']['qos_overrides./clock.subscription.depth'] == 10
    assert load_plant_config(path).mode == 'lockstep'
    bad = write(tmp_path, '/**:\n  ros__parameters:\n    use_sim_time: 5\n')
    with pytest.raises(ConfigError, match='use_sim_time = 5: must be true or false'):
        load_plant_config(bad)


@pytest.mark.parametrize('text, message', [
    ('/**:\n  ros__parameters:\n    a: &x 1.0\n    b: *x\n', 'alias \\*x at line 4'),
    ('tether_plant:\n  ros__parameters:\n    mode:\n', 'no value at line 3'),
    ('[' * 20_000 + ']' * 20_000, 'expected a mapping of node sections at line 1'),
    ('/**:\n  ros__parameters:\n' + ''.join('  ' * (i + 2) + f'n{i}:\n' for i in range(20))
     + '  ' * 22 + 'x: 1.0\n', 'nested deeper than 16 levels'),
    ('/**:\n  ros__parameters:\n    a: 1.0\n' + '#' * (1 << 20), 'larger than 1048576 bytes'),
    ('5:\n  ros__parameters:\n    a: 1.0\n', "unknown section '5'"),
])
def test_reader_refuses_with_one_line(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=message) as err:
        read_params_file(path)
    assert '\n' not in str(err.value)


def test_nodes_precheck_only_the_bounds_rcl_lacks(tmp_path):
    check_params_file(write(tmp_path, '/**:\n  ros__parameters:\n    a: &x 1.0\n    b: *x\n'))
    check_params_file(tmp_path / 'absent.yaml')  # rcl says why
    with pytest.raises(ConfigError, match=r'not a regular file \(a device\)'):
        check_params_file('/dev/zero')  # (never read: it has no end)
    big = tmp_path / 'big.yaml'
    big.write_bytes(b'#' * (MAX_FILE_BYTES + 1))
    with pytest.raises(ConfigError, match='larger than'):
        check_params_file(big)
    assert params_file_arguments(['plant', '--ros-args', '--params-file', 'a.yaml', '-p',
                                  'x:=1', '--params-file', 'b.yaml']) == ['a.yaml', 'b.yaml']


def test_an_integer_parameter_name_is_unknown(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    5: 1.0\n')
    with pytest.raises(ConfigError, match='unknown parameter\\(s\\) 5; see the README'):
        load_plant_config(path)


def test_a_ros2_param_dump_loads_back(tmp_path):
    """What ``ros2 param dump /tether_controller`` writes: unset parameters as null, rclpy's
    own parameters beside the rig's, the node's full name as section."""
    dump = {**{s.name: s.default for s in CONTROLLER_PARAMS + SHARED_PARAMS},
            'use_sim_time': False, 'start_type_description_service': True}
    path = tmp_path / 'dump.yaml'
    path.write_text(yaml.safe_dump({'/tether_controller': {'ros__parameters': dump}}))
    assert 'k1: null' in path.read_text()
    assert controller_values(path) == {s.name: s.default
                                       for s in SHARED_PARAMS + CONTROLLER_PARAMS}


@pytest.mark.parametrize('text, message', [
    ('tether_plant:\n  ros__parameters:\n    mode: realtime\ntether_controller:\n'
     '  ros__parameters:\n    law: linear\n',
     "mode is 'realtime' for tether_plant but 'lockstep' for tether_controller"),
    ('/**:\n  ros__parameters:\n    time_scale: 10.0\ntether_controller:\n  ros__parameters:\n'
     '    time_scale: 20.0\ntether_plant:\n  ros__parameters:\n    fault_seed: 1\n',
     'time_scale is 20.0 for tether_controller but 10.0 for tether_plant'),
])
def test_a_clock_set_for_one_node_only_is_refused_by_tools_and_nodes(tmp_path, text, message):
    path = write(tmp_path, text)
    for check in (read_params_file, check_params_file):
        with pytest.raises(ConfigError, match=message + ".*set it under /\\*\\*"):
            check(path)


@pytest.mark.parametrize('text', [
    '/**:\n  ros__parameters:\n    mode: realtime\n    time_scale: 10\n',
    '/**:\n  ros__parameters:\n    mode: realtime\ntether_plant:\n  ros__parameters:\n'
    '    mode: realtime\n    time_scale: 1\n',  # the same values in a node's section: agreed
    'tether_plant:\n  ros__parameters:\n    mode: realtime\n',  # one node's file (a dump)
])
def test_a_shared_clock_is_accepted(tmp_path, text):
    sections = read_params_file(write(tmp_path, text))
    assert {sections[s].get('mode') for s in sections} - {None} == {'realtime'}
    check_params_file(write(tmp_path, text))


def test_the_shipped_files_share_their_clock():
    for path in sorted(set(CONFIG.rglob('*.yaml')) - set(CONFIG.glob('campaigns/*'))):
        sections = read_params_file(path)  # check_shared_clock passes
        assert 'mode' in sections[SHARED_SECTION], path


def test_a_bad_clock_value_gets_its_own_error_not_the_split_clock_one(tmp_path):
    path = write(tmp_path, 'tether_plant:\n  ros__parameters:\n    mode: turbo\n'
                           'tether_controller:\n  ros__parameters:\n    law: linear\n')
    check_params_file(path)  # the node leaves it to the parameter's own check
    with pytest.raises(ConfigError, match='mode.*must be one of lockstep, realtime'):
        load_plant_config(path)


@pytest.mark.parametrize('name, value', [('command_seal', 'optional'), ('command_seal', False),
                                         ('controller', 'mine')])
def test_command_seal_and_controller_take_only_their_values(tmp_path, name, value):
    params = yaml.safe_load((CONFIG / 'default.yaml').read_text())
    params['/**/tether_plant']['ros__parameters'][name] = value
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump(params))
    with pytest.raises(ConfigError, match=name):
        load_plant_config(path)


def test_the_open_bench_and_an_external_controller_load(tmp_path):
    params = yaml.safe_load((CONFIG / 'default.yaml').read_text())
    params['/**/tether_plant']['ros__parameters'] |= {'command_seal': 'off',
                                                      'controller': 'external'}
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump(params))  # 'off' quoted, as the README says to write it
    config = load_plant_config(path)
    assert (config.command_seal, config.controller) == ('off', 'external')
    assert load_plant_config(CONFIG / 'default.yaml').command_seal == 'required'


@pytest.mark.parametrize('names, message', [(['tether recorder'], 'a ROS node name'),
                                            (['/sat1/'], 'a ROS node name'),
                                            (['1recorder'], 'a ROS node name')])
def test_wait_for_nodes_takes_node_names_only(tmp_path, names, message):
    params = yaml.safe_load((CONFIG / 'default.yaml').read_text())
    params['/**/tether_plant']['ros__parameters']['wait_for_nodes'] = names
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump(params))
    with pytest.raises(ConfigError, match=f'wait_for_nodes: .*{message}'):
        load_plant_config(path)


def test_wait_for_nodes_resolve_in_the_plants_namespace():
    assert node_name('tether_recorder', '/sat1') == '/sat1/tether_recorder'
    assert node_name('tether_recorder') == '/tether_recorder'
    assert node_name('/fleet/tether_recorder', '/sat1') == '/fleet/tether_recorder'
