"""The launch file against ``tether-hil run``: same nodes, same parameters, same namespace, a
rig's nodes shut down together (and no other rig's).

``launch`` and ``launch_ros`` are not installed (no ``ros2 launch`` in the PyPI wheels), so
``generate_launch_description()`` runs on stand-ins that keep what the file passes; the
launch arguments are substituted as ``launch_ros`` does (a plain value is read as YAML, a
``ParameterValue`` keeps its type) and the ``-p name:=value`` pairs of ``run`` as rcl does
(YAML).
"""
from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import types
from importlib import metadata
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from tether_controller.params import CONTROLLER_PARAMS
from tether_hil.present.view import VIEW_PARAMS
from tether_hil.rig import run
from tether_hil.rig.recorder_config import RECORDER_PARAMS
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE, VIEW_NODE
from tether_rig.params import SHARED_PARAMS
from tether_rig.process import PARENT_PID_ENV
from tether_sim.params import PLANT_PARAMS

LAUNCH_FILE = Path(__file__).resolve().parents[2] / 'launch' / 'tether_hil.launch.py'
NODE_NAMES = run.NODE_NAMES
DECLARED = {  # what each node declares (rclpy adds use_sim_time to every node)
    PLANT_NODE: {s.name for s in SHARED_PARAMS + PLANT_PARAMS} | {'use_sim_time'},
    CONTROLLER_NODE: {s.name for s in SHARED_PARAMS + CONTROLLER_PARAMS} | {'use_sim_time'},
    RECORDER_NODE: {s.name for s in SHARED_PARAMS + RECORDER_PARAMS} | {'use_sim_time'},
    VIEW_NODE: {s.name for s in SHARED_PARAMS + VIEW_PARAMS} | {'use_sim_time'},
}
ARGUMENTS = {'params_file': '/cfg/p.yaml', 'bag_path': '/bags/b1', 'overwrite': 'true',
             'stop_after_steps': '2172', 'view': 'true', 'controller': 'rig',
             'pairing_token': 'run-0123', 'namespace': 'sat1', 'freeze_parameters': 'true'}


class Recorded:
    """A stand-in for a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


def stub_modules() -> dict[str, types.ModuleType]:
    classes = {
        'launch': ['LaunchDescription'],
        'launch.actions': ['DeclareLaunchArgument', 'EmitEvent', 'LogInfo', 'OpaqueFunction',
                           'RegisterEventHandler', 'Shutdown'],
        'launch.conditions': ['IfCondition'],
        'launch.event_handlers': ['OnProcessExit', 'OnShutdown'],
        'launch.events': ['matches_action'],
        'launch.events.process': ['ShutdownProcess'],
        'launch.substitutions': ['EqualsSubstitution', 'LaunchConfiguration',
                                 'PathJoinSubstitution'],
        'launch_ros': [],
        'launch_ros.actions': ['Node'],
        'launch_ros.parameter_descriptions': ['ParameterValue'],
        'launch_ros.substitutions': ['FindPackageShare'],
    }
    modules = {}
    for name, names in classes.items():
        module = types.ModuleType(name)
        for cls in names:
            setattr(module, cls, type(cls, (Recorded,), {}))
        modules[name] = module
    return modules


def launch_file(monkeypatch):
    """The launch file as a module, on the stand-ins."""
    for name, module in stub_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('tether_hil_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def description(monkeypatch):
    """The launch file's LaunchDescription, built on the stand-ins."""
    return launch_file(monkeypatch).generate_launch_description()


def substitute(value, arguments):
    """A parameter value as launch_ros gives it to the node."""
    kind = type(value).__name__
    if kind == 'ParameterValue':
        text = substitute(value.args[0], arguments)
        return value.kwargs['value_type'](text)
    if kind == 'LaunchConfiguration':
        return yaml.safe_load(arguments[value.args[0]])
    return value


def launch_nodes(description, arguments):
    """node name -> (executable, params file argument, {parameter: value})."""
    nodes = {}
    for action in description.args[0]:
        if type(action).__name__ != 'Node':
            continue
        params_file, overrides = action.kwargs['parameters']
        assert type(params_file).__name__ == 'LaunchConfiguration'
        nodes[action.kwargs['name']] = (
            action.kwargs['executable'], arguments[params_file.args[0]],
            {k: substitute(v, arguments) for k, v in overrides.items()})
    return nodes


def run_nodes(arguments):
    """The same, from what ``tether-hil run`` gives its nodes: the params file, then its
    overrides (:func:`tether_hil.rig.run.node_overrides`, a node-scoped params file)."""
    overrides = run.node_overrides(Path(arguments['bag_path']),
                                   int(arguments['stop_after_steps']),
                                   overwrite=yaml.safe_load(arguments['overwrite']),
                                   pairing_token=arguments['pairing_token'],
                                   controller=arguments['controller'],
                                   freeze_parameters=yaml.safe_load(
                                       arguments['freeze_parameters']))
    args = run.node_args(Path(arguments['params_file']), Path('overrides.yaml'))
    assert args == ['--ros-args', '--params-file', arguments['params_file'],
                    '--params-file', 'overrides.yaml']
    return {NODE_NAMES[role]: (module, arguments['params_file'], overrides[NODE_NAMES[role]])
            for role, module in run.run_nodes(view=True)}


def test_every_node_gets_the_parameters_run_gives_it(description):
    launched, ran = launch_nodes(description, ARGUMENTS), run_nodes(ARGUMENTS)
    assert set(launched) == set(ran) == set(DECLARED)
    scripts = {e.name: e.load().module  # tether_rig.entry: the module it runs
               for e in metadata.entry_points(group='console_scripts')
               if e.value.startswith('tether_rig.entry:')}
    for name, (executable, params_file, values) in launched.items():
        module, run_params_file, run_values = ran[name]
        assert scripts[executable] == module, name  # the same program
        assert params_file == run_params_file
        assert values == run_values, name
        assert set(values) <= DECLARED[name], f'{name}: {set(values) - DECLARED[name]}'
    assert launched[RECORDER_NODE][2]['bag_path'] == '/bags/b1'
    assert launched[RECORDER_NODE][2]['overwrite'] is True


def test_a_numeric_bag_path_stays_a_string(description):
    arguments = ARGUMENTS | {'bag_path': '2026'}
    assert launch_nodes(description, arguments)[RECORDER_NODE][2]['bag_path'] == '2026'


def test_launch_arguments(description):
    declared = {a.args[0]: a.kwargs for a in description.args[0]
                if type(a).__name__ == 'DeclareLaunchArgument'}
    assert set(declared) == set(ARGUMENTS)
    assert declared['overwrite']['default_value'] == 'false'
    assert declared['stop_after_steps']['default_value'] == '0'
    assert declared['view']['default_value'] == 'false'
    assert declared['freeze_parameters']['default_value'] == 'false'


def test_the_view_node_starts_only_with_view_true(description):
    nodes = {a.kwargs['name']: a for a in description.args[0] if type(a).__name__ == 'Node'}
    condition = nodes[VIEW_NODE].kwargs['condition']
    assert type(condition).__name__ == 'IfCondition'
    assert condition.args[0].args == ('view',)
    assert all('condition' not in n.kwargs for name, n in nodes.items()
               if name not in (VIEW_NODE, CONTROLLER_NODE))


def test_controller_external_starts_no_controller_and_tells_the_plant(description):
    nodes = {a.kwargs['name']: a for a in description.args[0] if type(a).__name__ == 'Node'}
    condition = nodes[CONTROLLER_NODE].kwargs['condition']
    # (not LaunchConfigurationEquals: deprecated in Jazzy, a warning on every launch)
    assert type(condition).__name__ == 'IfCondition'
    equals = condition.args[0]
    assert type(equals).__name__ == 'EqualsSubstitution'
    assert equals.args[0].args == ('controller',) and equals.args[1] == 'rig'
    arguments = ARGUMENTS | {'controller': 'external', 'pairing_token': 'run-given'}
    launched = launch_nodes(description, arguments)
    assert launched[PLANT_NODE][2]['controller'] == 'external'
    assert launched[PLANT_NODE][2]['pairing_token'] == 'run-given'
    external = {NODE_NAMES[role] for role, _ in run.run_nodes(controller='external')}
    assert external == {PLANT_NODE, RECORDER_NODE}  # as tether-hil run --controller external
    assert launched[PLANT_NODE][2] == run_nodes(arguments)[PLANT_NODE][2]


def exit_handlers(description):
    return [a.args[0] for a in description.args[0] if type(a).__name__ == 'RegisterEventHandler'
            and type(a.args[0]).__name__ == 'OnProcessExit']


def shutdown_handler(description, maker: str):
    """The ``on_shutdown`` function that ``maker`` (a function of the launch file) made."""
    (handler,) = [a.args[0].kwargs['on_shutdown'] for a in description.args[0]
                  if type(a).__name__ == 'RegisterEventHandler'
                  and type(a.args[0]).__name__ == 'OnShutdown'
                  and a.args[0].kwargs['on_shutdown'].__qualname__.startswith(maker + '.')]
    return handler


@pytest.fixture
def two_rigs(monkeypatch):
    """The launch file included twice, as under two PushRosNamespace groups."""
    module = launch_file(monkeypatch)
    return module.generate_launch_description(), module.generate_launch_description()


def test_a_node_exit_stops_its_own_rig_only_naming_it(two_rigs):
    """One rig's end does not stop another's launch: a node's exit stops the other nodes of
    its rig (ShutdownProcess, each matching one of them), never the launch (Shutdown)."""
    mine, other = two_rigs
    nodes = [a for a in mine.args[0] if type(a).__name__ == 'Node']
    others = {id(a) for a in other.args[0] if type(a).__name__ == 'Node'}
    handlers = exit_handlers(mine)
    assert {id(h.kwargs['target_action']) for h in handlers} == {id(n) for n in nodes}
    for handler in handlers:
        node = handler.kwargs['target_action']
        log, *events = handler.kwargs['on_exit'](SimpleNamespace(returncode=0), None)
        assert type(log).__name__ == 'LogInfo'
        assert log.kwargs['msg'].startswith(f'{node.kwargs["name"]} exited with status 0')
        assert all(type(e).__name__ == 'EmitEvent' for e in events)
        stopped = [e.kwargs['event'].kwargs['process_matcher'].args[0] for e in events]
        assert all(type(e.kwargs['event']).__name__ == 'ShutdownProcess' for e in events)
        assert {id(n) for n in stopped} == {id(n) for n in nodes} - {id(node)}
        assert not {id(n) for n in stopped} & others


@pytest.mark.parametrize('returncode', [2, 3, -9])
def test_a_node_that_fails_fails_the_launch(description, returncode):
    """An exception in an event handler is what makes launch's ``run()`` return 1 (launch
    3.4, ``LaunchService.run_async``); a Shutdown action alone leaves it 0. The rig's
    shutdown handler raises, naming the node, once the launch shuts down."""
    fail = shutdown_handler(description, 'fail_at_shutdown')
    assert fail(SimpleNamespace(due_to_sigint=False), None) is None  # nothing failed
    handler = exit_handlers(description)[0]
    name = handler.kwargs['target_action'].kwargs['name']
    handler.kwargs['on_exit'](SimpleNamespace(returncode=returncode), None)  # no raise here
    with pytest.raises(RuntimeError, match=f'^{name} exited with status {returncode}$'):
        fail(SimpleNamespace(due_to_sigint=False), None)


def test_a_failing_rig_does_not_fail_another(two_rigs):
    mine, other = two_rigs
    exit_handlers(mine)[0].kwargs['on_exit'](SimpleNamespace(returncode=2), None)
    assert shutdown_handler(other, 'fail_at_shutdown')(
        SimpleNamespace(due_to_sigint=False), None) is None
    with pytest.raises(RuntimeError):
        shutdown_handler(mine, 'fail_at_shutdown')(SimpleNamespace(due_to_sigint=False), None)


def test_the_namespace_is_the_runs_clock_included(description):
    """``namespace:=sat1`` gives each node the ROS arguments ``run --namespace sat1`` gives
    it (launch_ros: ``-r __ns:=/sat1`` from the namespace, ``-r FROM:=TO`` per remapping)."""
    from tether_rig.sections import check_namespace

    for node in (a for a in description.args[0] if type(a).__name__ == 'Node'):
        namespace = node.kwargs['namespace']
        assert type(namespace).__name__ == 'LaunchConfiguration'
        ns = '/' + ARGUMENTS[namespace.args[0]]
        launched = ['-r', f'__ns:={ns}'] + [arg for src, dst in node.kwargs['remappings']
                                            for arg in ('-r', f'{src}:={dst}')]
        assert launched == run.namespace_args(check_namespace(ns))
    arguments = {a.args[0]: a.kwargs for a in description.args[0]
                 if type(a).__name__ == 'DeclareLaunchArgument'}
    assert arguments['namespace']['default_value'] == ''  # the enclosing one


def test_every_node_follows_the_launch_process(description):
    nodes = [a for a in description.args[0] if type(a).__name__ == 'Node']
    assert len(nodes) == 4
    for node in nodes:  # the file is evaluated in the launch process: this one here
        assert node.kwargs['additional_env'] == {PARENT_PID_ENV: str(os.getpid())}


def test_a_missing_params_file_fails_the_launch_before_any_node(description, tmp_path):
    actions = description.args[0]
    (check,) = [a for a in actions if type(a).__name__ == 'OpaqueFunction']
    first_node = min(i for i, a in enumerate(actions) if type(a).__name__ == 'Node')
    assert actions.index(check) < first_node
    function = check.kwargs['function']
    for path in (tmp_path / 'nosuch.yaml', tmp_path):
        context = SimpleNamespace(launch_configurations={'params_file': str(path)})
        with pytest.raises(RuntimeError, match=f'params_file:={path}: not a file'):
            function(context)
    (tmp_path / 'p.yaml').write_text('{}\n')
    context = SimpleNamespace(launch_configurations={'params_file': str(tmp_path / 'p.yaml')})
    assert function(context) == []


def test_a_sigint_to_launch_alone_reaches_every_running_node(description):
    on_shutdown = shutdown_handler(description, 'interrupt_on_sigint')
    nodes = [a for a in description.args[0] if type(a).__name__ == 'Node']
    children = [subprocess.Popen(['sleep', '60']) for _ in nodes[:-1]]
    try:
        for node, child in zip(nodes, children):
            node.process_details = {'pid': child.pid}
        nodes[-1].process_details = None  # not started
        assert on_shutdown(SimpleNamespace(due_to_sigint=False), None) is None
        assert all(c.poll() is None for c in children)  # launch signals them itself
        on_shutdown(SimpleNamespace(due_to_sigint=True), None)
        assert [c.wait(timeout=10) for c in children] == [-signal.SIGINT] * len(children)
    finally:
        for child in children:
            child.kill()
            child.wait()
