"""A 10 kHz `force` flood from its own process, for the flood test
(test_reliability.py) and bench/bench_flood.py:

    python bench/flooder.py TOPIC SECONDS [nowait]

Publishes WrenchStamped (frame node_60, a varying force) at 10 kHz, a busy
wait between messages (Python's sleep is too coarse), for SECONDS, after
waiting up to 20 s for a subscriber (not with ``nowait``: a topic nobody
takes); then 25 N five times, the value that must win.  Prints the rate
it reached (messages/s).
"""
import sys
import time

from geometry_msgs.msg import WrenchStamped
import rclpy

rclpy.init()
node = rclpy.create_node("flooder")
pub = node.create_publisher(WrenchStamped, sys.argv[1], 10)
if sys.argv[3:] != ["nowait"]:
    end = time.monotonic() + 20
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
t0, k = time.monotonic(), 0
m = WrenchStamped()
m.header.frame_id = "node_60"
while time.monotonic() - t0 < float(sys.argv[2]):
    k += 1
    m.wrench.force.y = float(k % 100)
    pub.publish(m)
    target = t0 + k / 10000.0
    while time.monotonic() < target:
        pass
m.wrench.force.y = 25.0
for _ in range(5):
    pub.publish(m)
    time.sleep(0.05)
print(k / (time.monotonic() - t0))
