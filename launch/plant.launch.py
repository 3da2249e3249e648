"""Start one or more fracdamp plants.

    ros2 launch fracdamp_ros plant.launch.py namespace:=rig1
    ros2 launch fracdamp_ros plant.launch.py namespace:=rig count:=3   # /rig1, /rig2, /rig3
    ros2 launch fracdamp_ros plant.launch.py params_file:=/path/to/my.yaml

Arguments: ``namespace`` (default: none), ``params_file`` (default: the
installed config/shaft.yaml; its ``/**/shaft:`` section applies in any
namespace), ``count`` (plants; with more than one, each gets the namespace
followed by its number).  In sim time (``real_time_factor: 0``) keep one
clock source per domain: only the first plant publishes /clock.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def _plants(context):
    ns = LaunchConfiguration("namespace").perform(context).strip("/")
    params_file = LaunchConfiguration("params_file").perform(context)
    count = int(LaunchConfiguration("count").perform(context))
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    names = [ns] if count == 1 else [f"{ns or 'rig'}{i}" for i in range(1, count + 1)]
    return [Node(package="fracdamp_ros", executable="shaft_node", name="shaft",
                 namespace=name, output="screen", emulate_tty=True,
                 parameters=[params_file] + ([] if i == 0 else [{"clock.publish": False}]))
            for i, name in enumerate(names)]


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory("fracdamp_ros"), "config", "shaft.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the plant"),
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="parameter file (sections /**/shaft:)"),
        DeclareLaunchArgument("count", default_value="1", description="number of plants"),
        OpaqueFunction(function=_plants),
    ])
