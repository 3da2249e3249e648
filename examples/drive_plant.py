"""Drive a running plant from Python: a force pulse at mid-span, the end
displacement it causes, a bearing that softens, and the new eigenmodes.

    scripts/run.sh &                  # or: ros2 run fracdamp_ros shaft_node
    python examples/drive_plant.py
"""
import json
import time

from geometry_msgs.msg import PointStamped, WrenchStamped
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger


def call(node, cli, req):
    if not cli.wait_for_service(timeout_sec=10.0):
        raise SystemExit(f"{cli.srv_name} is not available: is the plant running?")
    fut = cli.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
    return fut.result()


def main():
    rclpy.init()
    node = rclpy.create_node("drive_plant")
    samples = []
    node.create_subscription(PointStamped, "end_displacement",
                             lambda m: samples.append(m.point.y), 100)
    force = node.create_publisher(WrenchStamped, "force", 10)
    # discovery takes a moment: wait until the plant takes our forces and
    # its end displacement reaches us (both directions matched), 30 s at most
    end = time.monotonic() + 30
    print("waiting for the plant (force subscriber, end_displacement samples) ...")
    while (force.get_subscription_count() == 0 or not samples) and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    if force.get_subscription_count() == 0 or not samples:
        raise SystemExit("no plant answered within 30 s: is shaft_node running in this namespace and "
                         "ROS_DOMAIN_ID?")
    samples.clear()
    msg = WrenchStamped()
    msg.header.frame_id = "node_30"          # mid-span of the 60-element shaft
    msg.wrench.force.y = 100.0               # N, held until the next message
    force.publish(msg)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:
        rclpy.spin_once(node, timeout_sec=0.01)
    msg.wrench.force.y = 0.0
    force.publish(msg)
    if samples:
        print(f"end displacement during the pulse: max {max(samples) * 1e3:.4f} mm ({len(samples)} samples)")
    else:
        print("no end displacement sample arrived during the pulse")

    setp = node.create_client(SetParameters, "shaft/set_parameters")
    req = SetParameters.Request()
    req.parameters = [Parameter("bearing_left.k", value=5e3).to_parameter_msg(),
                      Parameter("bearing_left.alpha", value=0.6).to_parameter_msg()]
    res = call(node, setp, req).results
    print("parameter change:", [(r.successful, r.reason) for r in res])
    modes = json.loads(call(node, node.create_client(Trigger, "compute_eigenmodes"), Trigger.Request()).message)
    for m in modes["modes"][:3]:
        print(f"mode {m['mode']}: {m['frequency_hz']:.3f} Hz, loss factor {m['loss_factor']:.4f}")
    rclpy.get_global_executor().shutdown()   # a wait it stopped in may hold the node's entities
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
