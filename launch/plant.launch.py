"""Start one or more fracdamp plants.

    ros2 launch fracdamp_ros plant.launch.py namespace:=rig1
    ros2 launch fracdamp_ros plant.launch.py namespace:=rig count:=3   # /rig1, /rig2, /rig3
    ros2 launch fracdamp_ros plant.launch.py model:=rotor use_sim_time:=true log_level:=debug
    ros2 launch fracdamp_ros plant.launch.py params_file:=/path/to/my.yaml

Arguments: ``namespace`` (default: none); ``model`` (``shaft``,
``oscillator`` or ``rotor``: the installed config/<model>.yaml, its
``/**/shaft:`` section applying in any namespace); ``params_file`` (a file
of your own instead of the model's); ``use_sim_time`` (follow the domain's
/clock); ``log_level`` (debug, info, warn, error); ``count`` (plants; with
more than one, each gets the namespace followed by its number).  In sim
time (``real_time_factor: 0``) keep one clock source per domain: only the
first plant publishes /clock.  The log is coloured only on a terminal.
"""
import os
import sys

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

MODELS = ("shaft", "oscillator", "rotor")


def _plants(context):
    value = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    ns = value("namespace").strip("/")
    model = value("model")
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    params_file = value("params_file") or os.path.join(
        get_package_share_directory("fracdamp_ros"), "config", f"{model}.yaml")
    count = int(value("count"))
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    sim_time = value("use_sim_time").lower() in ("true", "1", "yes")
    tty = sys.stdout.isatty()
    names = [ns] if count == 1 else [f"{ns or 'rig'}{i}" for i in range(1, count + 1)]
    return [Node(package="fracdamp_ros", executable="shaft_node", name="shaft",
                 namespace=name, output="screen", emulate_tty=tty,
                 additional_env={"RCUTILS_COLORIZED_OUTPUT": "1" if tty else "0"},
                 ros_arguments=["--log-level", value("log_level")],
                 parameters=[params_file, {"use_sim_time": sim_time}]
                 + ([] if i == 0 else [{"clock.publish": False}]))
            for i, name in enumerate(names)]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the plant"),
        DeclareLaunchArgument("model", default_value="shaft", choices=list(MODELS),
                              description="the installed configuration config/<model>.yaml"),
        DeclareLaunchArgument("params_file", default_value="",
                              description="a parameter file of your own (sections /**/shaft:) instead"),
        DeclareLaunchArgument("use_sim_time", default_value="false", choices=["true", "false"],
                              description="follow the domain's /clock"),
        DeclareLaunchArgument("log_level", default_value="info", choices=["debug", "info", "warn", "error"],
                              description="the plant's log level"),
        DeclareLaunchArgument("count", default_value="1", description="number of plants"),
        OpaqueFunction(function=_plants),
    ])
