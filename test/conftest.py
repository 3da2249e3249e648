"""Test isolation: DDS stays on loopback, in a domain of this run's own."""
import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
if int(os.environ["ROS_DOMAIN_ID"]) > 101:
    os.environ["ROS_DOMAIN_ID"] = str(int(os.environ["ROS_DOMAIN_ID"]) % 100 + 1)

import sys  # noqa: E402

# the PyPI ROS wheels keep their ament index under the venv prefix
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
