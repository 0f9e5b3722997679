"""Start the plant, the controller and the recorder with one params file.

    ros2 launch tether_hil tether_hil.launch.py params_file:=/path/to/params.yaml \\
        bag_path:=my_bag overwrite:=false stop_after_steps:=0 view:=false

The same three processes, with the same parameters, that ``tether-hil run`` starts (both
take them from :func:`tether_hil.rig.run.node_parameters`): the controller and the recorder run
on the plant's simulation clock (/clock), and the plant holds its first state until both
have subscribed. When any node exits (the plant after ``stop_after_steps``, a recorder that
refuses its bag path with status 2, a crash) the whole launch shuts down, and the reason
names the node and its exit status, so nothing waits for a node that is gone. Ctrl-C (a
SIGINT to every node and to launch) finalises the bag: the nodes ignore the repeated signal.
``view:=true`` also starts the view node (``tether/markers`` for Foxglove, recorded), as
``tether-hil run --view`` does. ``controller:=external`` starts the plant and the recorder
only, for a controller brought to the rig (``docs/contract.md``), as ``tether-hil run
--controller external`` does; ``pairing_token:=TOKEN`` is the run's token (it wins over the
params file's, as the run's does; default empty, the token an empty key).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, RegisterEventHandler, Shutdown
from launch.conditions import IfCondition, LaunchConfigurationEquals
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from tether_hil.rig.run import node_parameters


def shutdown_on_exit(node, name):
    """Shut the whole launch down when ``node`` exits, naming it and its exit status."""
    def on_exit(event, context):
        return [Shutdown(reason=f'{name} exited with status {event.returncode}')]
    return RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    values = {
        'bag_dir': ParameterValue(LaunchConfiguration('bag_path'), value_type=str),
        'steps': LaunchConfiguration('stop_after_steps'),
        'overwrite': LaunchConfiguration('overwrite'),
        'pairing_token': ParameterValue(LaunchConfiguration('pairing_token'), value_type=str),
        'controller': LaunchConfiguration('controller'),
    }
    plant = Node(package='tether_hil', executable='plant', name='tether_plant',
                 parameters=[params_file, node_parameters('plant', **values)],
                 output='screen')
    controller = Node(package='tether_hil', executable='controller', name='tether_controller',
                      parameters=[params_file, node_parameters('controller', **values)],
                      condition=LaunchConfigurationEquals('controller', 'rig'),
                      output='screen')
    recorder = Node(package='tether_hil', executable='recorder', name='tether_recorder',
                    parameters=[params_file, node_parameters('recorder', **values)],
                    output='screen')
    view = Node(package='tether_hil', executable='view', name='tether_view',
                parameters=[params_file, node_parameters('view', **values)],
                condition=IfCondition(LaunchConfiguration('view')), output='screen')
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
        DeclareLaunchArgument('controller', default_value='rig', choices=['rig', 'external'],
                              description='rig: start the rig\'s controller; external: the '
                                          'plant and the recorder only, for a controller '
                                          'brought to the rig (docs/contract.md)'),
        DeclareLaunchArgument('pairing_token', default_value='',
                              description='the pairing_token of plant and controller (the '
                                          'key of the command seal, docs/contract.md)'),
        recorder, view, controller, plant,  # the order of tether-hil run --view
        shutdown_on_exit(recorder, 'tether_recorder'),
        shutdown_on_exit(controller, 'tether_controller'),
        shutdown_on_exit(plant, 'tether_plant'),
        shutdown_on_exit(view, 'tether_view'),
    ])
