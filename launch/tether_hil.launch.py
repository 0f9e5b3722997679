"""Start the plant, the controller and the recorder with one params file.

    ros2 launch tether_hil tether_hil.launch.py params_file:=/path/to/params.yaml

The same three processes that ``tether-hil run`` starts; the controller and the recorder run
on the plant's simulation clock (/clock), and the plant holds its first state until both
have subscribed (the recorder subscribes once it has the other nodes' parameters).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    bag_path = LaunchConfiguration('bag_path')
    sim_time = {'use_sim_time': True}
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare('tether_hil'), 'config', 'default.yaml']),
            description='ROS 2 params file shared by the three nodes'),
        DeclareLaunchArgument('bag_path', default_value='tether_hil_bag',
                              description='folder of the rosbag2 MCAP bag to write'),
        Node(package='tether_hil', executable='plant', name='tether_plant',
             parameters=[params_file, {'wait_for_subscribers': 2}],  # controller, recorder
             output='screen'),
        Node(package='tether_hil', executable='controller', name='tether_controller',
             parameters=[params_file, sim_time], output='screen'),
        Node(package='tether_hil', executable='recorder', name='tether_recorder',
             parameters=[params_file, sim_time, {'bag_path': bag_path}], output='screen'),
    ])
