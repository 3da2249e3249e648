"""Take the rotor through its first critical speed and back: speed commands
on the joint ``spin`` of ``joint_commands`` (a velocity is a speed command,
ramped by the plant at rotor.max_acceleration), stamped with the plant time
they act at, for a plant in ``sync.mode: follow`` (it runs, as fast as it
can, up to the newest stamp: the same recording on any machine).

    ros2 run fracdamp_ros shaft_node --ros-args --params-file config/rotor.yaml \\
        -p sync.mode:=follow -p real_time_factor:=0.0 -p run.duration:=8.0
    python examples/run_up.py
    fracdamp analyze runs/<the newest file>.mcap --out run_up

The shipped rotor starts at 150 rad/s; at 0.5 s it is told 350 rad/s
(through its first forward critical speed, 238 rad/s, at 100 rad/s^2), at
4.5 s 100 rad/s (back through it), and the last command, at 8 s, covers
the run to its end.  Against a free real-time plant (its stamps on the
system clock) the same commands go unstamped, each when its time has come
on the plant's clock.  Prints the speed and the largest probe reading as
the plant reports them.
"""
import argparse
import math

from geometry_msgs.msg import PointStamped
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def command(t: float, speed: float) -> JointState:
    m = JointState()
    sec, ns = divmod(int(round(t * 1e9)), 1_000_000_000)
    m.header.stamp.sec, m.header.stamp.nanosec = sec, ns
    m.name, m.velocity = ["spin"], [float(speed)]
    return m


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--up", type=float, default=350.0, help="speed of the run-up (rad/s)")
    p.add_argument("--down", type=float, default=100.0, help="speed of the coast-down (rad/s)")
    p.add_argument("--end", type=float, default=8.0, help="plant time of the last command (s)")
    p.add_argument("--namespace", default="", help="the plant's namespace (e.g. /rig1)")
    a = p.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("run_up")
    ns = a.namespace.rstrip("/")
    seen = {"t": 0.0, "speed": float("nan"), "peak": 0.0, "peak_speed": float("nan")}

    def on_state(m):
        seen["t"] = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        seen["speed"] = m.velocity[-1]

    def on_probes(m):
        r = max(abs(x) for x in m.position[:-1]) if len(m.position) > 1 else 0.0
        if r > seen["peak"]:
            seen["peak"], seen["peak_speed"] = r, seen["speed"]

    node.create_subscription(JointState, f"{ns}/shaft_state", on_state, RELIABLE)
    node.create_subscription(JointState, f"{ns}/probes", on_probes, RELIABLE)
    pub = node.create_publisher(JointState, f"{ns}/joint_commands", RELIABLE)
    waited = 0.0
    while pub.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.1)
        waited += 0.1
        if waited > 30:
            raise SystemExit(f"no plant subscribes to {ns}/joint_commands: is it running?")
    plan = ((0.5, a.up), (4.5, a.down), (a.end, a.down))
    first = []                 # the plant's first sample says which clock it runs on (a follow plant
    node.create_subscription(  # waiting at 0 republishes it)
        PointStamped, f"{ns}/end_displacement",
        lambda m: first.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec), RELIABLE)
    while not first and rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.1)
    t0 = first[0]
    if t0 > 1e6:
        # a free plant on the system clock: each command sent unstamped (it acts
        # at once) when that much time has passed on the plant's clock
        print("the plant runs on the system clock: commands sent as their times come", flush=True)
        pending = [(t0 + t, w) for t, w in plan]
    else:                                          # follow (or sim time): stamped with the plant time they act at
        for t, w in plan:
            pub.publish(command(t, w))
        pending = []
    printed = -1.0
    while seen["t"] - t0 < a.end - 0.011 and rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.05 if pending else 1.0)
        while pending and seen["t"] >= pending[0][0]:
            pub.publish(command(0.0, pending.pop(0)[1]))
        if seen["t"] - printed >= 0.5:
            printed = seen["t"]
            print(f"t {seen['t'] - t0:5.2f} s  speed {seen['speed']:6.1f} rad/s  largest probe reading so far "
                  f"{seen['peak'] * 1e6:7.2f} µm", flush=True)
        if pub.get_subscription_count() == 0:
            break                                  # the plant finished
    if not math.isnan(seen["peak_speed"]):
        print(f"peak reading {seen['peak'] * 1e6:.2f} µm at {seen['peak_speed']:.1f} rad/s")
    rclpy.get_global_executor().shutdown()   # a wait it stopped in may hold the node's entities
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
