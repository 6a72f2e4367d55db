"""Test publisher for the recorder benchmark: bursts of /joint_states at given rates.

``python -m nnref.bench.burst --rates 1000 2000 --seconds 2 --output sent.json`` waits (bounded)
for a subscriber, then publishes, for each rate i, ``rate * seconds`` JointState messages paced
on the wall clock, stamped sec = i + 1, nanosec = n (so that the bag tells the bursts apart),
pauses ``--gap`` seconds between bursts and writes what it sent and the rate it achieved.
"""

import argparse
import json
import sys
import time

from builtin_interfaces.msg import Time
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from nnref.lockstep.topics import JOINT_NAMES, JOINT_STATES
from nnref.nodes.interface.qos import STEP_QOS


def main(args=None):
    """Publish the bursts; exit 3 if no subscriber matched within --wait seconds."""
    parser = argparse.ArgumentParser(prog='python -m nnref.bench.burst')
    parser.add_argument('--rates', type=float, nargs='+', default=[1000.0, 2000.0, 5000.0])
    parser.add_argument('--seconds', type=float, default=2.0, help='length of each burst')
    parser.add_argument('--gap', type=float, default=1.0, help='pause after each burst [s]')
    parser.add_argument('--wait', type=float, default=20.0, help='subscriber wait [s]')
    parser.add_argument('--topic', default=JOINT_STATES)
    parser.add_argument('--output', required=True)
    ns = parser.parse_args(args)
    rclpy.init()
    node = Node('bench_burst')
    pub = node.create_publisher(JointState, ns.topic, STEP_QOS)
    status = 0
    try:
        deadline = time.monotonic() + ns.wait
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        if pub.get_subscription_count() < 1:
            print('burst: no subscriber matched', file=sys.stderr)
            status = 3
            return status
        time.sleep(0.5)  # let the remaining endpoints finish matching
        bursts = []
        for i, rate in enumerate(ns.rates):
            n = max(1, int(round(rate * ns.seconds)))
            msg = JointState(name=list(JOINT_NAMES), position=[0.0, 0.0], velocity=[0.0, 0.0],
                             effort=[0.0, 0.0])
            start = time.monotonic()
            for k in range(n):
                target = start + k / rate
                while True:
                    delay = target - time.monotonic()
                    if delay <= 0.0:
                        break
                    time.sleep(delay if delay > 0.0005 else 0.0)
                msg.header.stamp = Time(sec=i + 1, nanosec=k)
                pub.publish(msg)
            elapsed = time.monotonic() - start
            bursts.append({'rate': rate, 'sent': n, 'seconds': elapsed,
                           'achieved_rate': n / elapsed if elapsed > 0 else float('inf')})
            time.sleep(ns.gap)
        with open(ns.output, 'w', encoding='utf-8') as f:
            json.dump({'topic': ns.topic, 'bursts': bursts}, f, indent=1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
