"""A model for fracdamp_ros from a package of its own: a 2-DOF oscillator.

    pip install ./examples/twodof_model          (beside fracdamp_ros)
    ros2 run fracdamp_ros shaft_node --ros-args -p model:=twodof

The entry point is all fracdamp_ros needs to find it."""
from setuptools import setup

setup(
    name="twodof-model",
    version="0.1.0",
    packages=["twodof_model"],
    install_requires=["numpy"],
    entry_points={"fracdamp_ros.models": ["twodof = twodof_model:SPEC"]},
)
