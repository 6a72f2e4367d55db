"""A foreign, passive /joint_states subscriber (run as its own process): it only listens.

``python listener.py NAME`` subscribes as node NAME with the interface QoS and prints
'listening' once the subscription exists; it runs until SIGINT or SIGTERM.
"""

import signal
import sys

import rclpy
from rclpy.node import Node

from nnref.lockstep.topics import JOINT_STATES
from nnref.nodes.interface.messages import MESSAGE_TYPES
from nnref.nodes.interface.qos import STEP_QOS


def main():
    rclpy.init()
    node = Node(sys.argv[1])
    node.create_subscription(MESSAGE_TYPES[JOINT_STATES], JOINT_STATES, lambda msg: None,
                             STEP_QOS)
    print('listening', flush=True)
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.append(True))
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
