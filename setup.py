"""ament_python build of fracdamp_ros (colcon build / ros2 run)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "fracdamp_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("bin", ["scripts/fracdamp"]),
    ],
    install_requires=["setuptools", "numpy", "scipy", "mcap", "zstandard"],
    zip_safe=True,
    maintainer="fracdamp_ros maintainers",
    maintainer_email="fracdamp@example.com",
    description="Real-time shaft on fractional-damping bearings for ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "shaft_node = fracdamp_ros.ros.shaft_node:main",
            "shaft_lifecycle_node = fracdamp_ros.ros.lifecycle_node:main",
            "excite = fracdamp_ros.ros.excite:main",
            "fracdamp = fracdamp_ros.cli:main",
        ],
    },
)
