"""Start the plant, the controller and the recorder with one params file.

    ros2 launch tether_hil tether_hil.launch.py params_file:=/path/to/params.yaml \\
        bag_path:=my_bag overwrite:=false stop_after_steps:=0 view:=false namespace:=sat1

The same three processes, with the same parameters, that ``tether-hil run`` starts (both
take them from :func:`tether_hil.rig.run.node_parameters`): the controller and the recorder run
on the plant's simulation clock (/clock), and the plant holds its first state until both
have subscribed. ``namespace:=NAME`` (as ``tether-hil run --namespace NAME``; under a
``PushRosNamespace`` too) puts the nodes in it, and each node remaps ``/clock`` and
``/diagnostics`` to ``clock`` and ``diagnostics``, relative names, so a rig in a namespace
keeps its clock to itself (``/sat1/clock``; the root namespace's is ``/clock``). When any
node exits (the plant after ``stop_after_steps``, a recorder that refuses its bag path with
status 2, a crash) the other nodes of this rig, and only those, are stopped (a
``ShutdownProcess`` for each: a second rig of the same launch runs on) with a line naming
the node and its exit status, so nothing waits for a node that is gone; launch ends once
every rig has. A node that exits with a status other than 0 (a refusing recorder: 2) fails
the launch: at its shutdown an event handler raises, naming it, and ``ros2 launch`` exits 1.
A ``params_file`` that is not a file fails it before
any node starts (launch_ros would only warn, and the rig run on built-in defaults). Ctrl-C
(a SIGINT to every node and to launch) finalises the bag: the nodes ignore the repeated
signal; a SIGINT to launch alone (which then signals no node, thinking the terminal did) is
passed on to the nodes at once, so the bag is finalised within launch's 5 s before SIGTERM.
Each node follows the launch process (``TETHER_HIL_PARENT_PID``, see
:mod:`tether_rig.runtime`): a SIGTERM to launch, which ends it without stopping its
processes, stops them too, and the recorder finalises the bag. ``view:=true`` also starts
the view node (``tether/markers`` for Foxglove, recorded), as ``tether-hil run --view``
does. ``controller:=external`` starts the plant and the
recorder only, for a controller brought to the rig (``docs/contract.md``), as ``tether-hil
run --controller external`` does; ``pairing_token:=TOKEN`` is the run's token (it wins over
the params file's, as the run's does; default empty, the token an empty key).
"""
import os
import signal
from pathlib import Path

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction,
                            RegisterEventHandler)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit, OnShutdown
from launch.events import matches_action
from launch.events.process import ShutdownProcess
from launch.substitutions import (EqualsSubstitution, LaunchConfiguration,
                                  PathJoinSubstitution)
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from tether_hil.rig.run import node_parameters
from tether_rig.process import PARENT_PID_ENV
from tether_rig.sections import GLOBAL_TOPICS


def stop_rig_on_exit(node, name, rig, failures):
    """When ``node`` exits, stop the other nodes of its rig (``rig``), and only those, with a
    line naming it and its exit status; a status other than 0 goes into ``failures``
    (:func:`fail_at_shutdown`)."""
    def on_exit(event, context):
        reason = f'{name} exited with status {event.returncode}'
        if event.returncode != 0:
            failures.append(reason)
        return [LogInfo(msg=f'{reason}: stopping the other nodes of this rig')] + [
            EmitEvent(event=ShutdownProcess(process_matcher=matches_action(other)))
            for other in rig if other is not node]
    return RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))


def fail_at_shutdown(failures):
    """At launch's shutdown, raise naming the nodes of this rig that failed: an error in an
    event handler is what makes ``ros2 launch`` exit 1."""
    def on_shutdown(event, context):
        if failures:
            raise RuntimeError('; '.join(failures))
        return None
    return RegisterEventHandler(OnShutdown(on_shutdown=on_shutdown))


def require_params_file(context):
    """Fail the launch, before any node starts, if ``params_file`` is not a file."""
    path = context.launch_configurations['params_file']
    if not Path(path).is_file():
        raise RuntimeError(f'params_file:={path}: not a file (the nodes would run on their '
                           'built-in defaults)')
    return []


def interrupt_on_sigint(nodes):
    """On a shutdown caused by SIGINT to launch, SIGINT each running node: launch signals
    none itself (it assumes the terminal sent Ctrl-C to all) until SIGTERM 5 s later."""
    def on_shutdown(event, context):
        if not event.due_to_sigint:
            return None
        for node in nodes:
            details = node.process_details or {}  # None: not started (or never: a condition)
            if details.get('pid') is not None:  # set once the process runs
                try:
                    os.kill(details['pid'], signal.SIGINT)
                except ProcessLookupError:
                    pass
        return None
    return RegisterEventHandler(OnShutdown(on_shutdown=on_shutdown))


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    values = {
        'bag_dir': ParameterValue(LaunchConfiguration('bag_path'), value_type=str),
        'steps': LaunchConfiguration('stop_after_steps'),
        'overwrite': LaunchConfiguration('overwrite'),
        'pairing_token': ParameterValue(LaunchConfiguration('pairing_token'), value_type=str),
        'controller': LaunchConfiguration('controller'),
        'freeze_parameters': LaunchConfiguration('freeze_parameters'),
    }
    # this file runs in the launch process: its PID is the nodes' parent's; every node in
    # the rig's namespace, its clock and diagnostics too (relative: /NS/clock)
    common = {'additional_env': {PARENT_PID_ENV: str(os.getpid())}, 'output': 'screen',
              'namespace': LaunchConfiguration('namespace'),
              'remappings': [(topic, topic.lstrip('/')) for topic in GLOBAL_TOPICS]}
    plant = Node(package='tether_hil', executable='plant', name='tether_plant',
                 parameters=[params_file, node_parameters('plant', **values)], **common)
    controller = Node(package='tether_hil', executable='controller', name='tether_controller',
                      parameters=[params_file, node_parameters('controller', **values)],
                      condition=IfCondition(EqualsSubstitution(
                          LaunchConfiguration('controller'), 'rig')), **common)
    recorder = Node(package='tether_hil', executable='recorder', name='tether_recorder',
                    parameters=[params_file, node_parameters('recorder', **values)], **common)
    view = Node(package='tether_hil', executable='view', name='tether_view',
                parameters=[params_file, node_parameters('view', **values)],
                condition=IfCondition(LaunchConfiguration('view')), **common)
    rig = (recorder, view, controller, plant)  # the order of tether-hil run --view
    failures = []  # this rig's nodes that exited with a status other than 0
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare('tether_hil'), 'config', 'default.yaml']),
            description='ROS 2 params file shared by the three nodes'),
        DeclareLaunchArgument('bag_path', default_value='tether_hil_bag',
                              description='folder of the rosbag2 MCAP bag to write'),
        DeclareLaunchArgument('overwrite', default_value='false', choices=['true', 'false'],
                              description='replace an existing bag at bag_path (the old one '
                                          'stays until the new one is finalised)'),
        DeclareLaunchArgument('stop_after_steps', default_value='0',
                              description='the plant stops after this many steps, and the '
                                          'launch with it (0: until Ctrl-C)'),
        DeclareLaunchArgument('view', default_value='false', choices=['true', 'false'],
                              description='also start the view node: tether/markers for '
                                          'Foxglove, recorded in the bag'),
        OpaqueFunction(function=require_params_file),
        DeclareLaunchArgument('controller', default_value='rig', choices=['rig', 'external'],
                              description='rig: start the rig\'s controller; external: the '
                                          'plant and the recorder only, for a controller '
                                          'brought to the rig (docs/contract.md)'),
        DeclareLaunchArgument('pairing_token', default_value='',
                              description='the pairing_token of plant and controller (the '
                                          'key of the command seal, docs/contract.md)'),
        DeclareLaunchArgument('freeze_parameters', default_value='false',
                              choices=['true', 'false'],
                              description='true: every node refuses run-time parameter '
                                          'changes (as tether-hil run --freeze-parameters); '
                                          'wins over the params file'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='ROS namespace of the rig\'s nodes, topics and clock '
                                          '(/NAME/clock), as tether-hil run --namespace; '
                                          'default: the enclosing one (the root)'),
        *rig,
        interrupt_on_sigint(rig),
        fail_at_shutdown(failures),
        *(stop_rig_on_exit(node, name, rig, failures) for node, name in (
            (recorder, 'tether_recorder'), (controller, 'tether_controller'),
            (plant, 'tether_plant'), (view, 'tether_view'))),
    ])
