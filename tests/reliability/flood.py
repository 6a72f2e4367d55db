"""A foreign participant that floods one input of the graph (run as its own process).

``python flood.py TOPIC SECONDS [--after TEXT --log FILE]`` publishes messages of the topic's
interface type on TOPIC as fast as it can for SECONDS: reliable and keep_last(100) like the
graph's own publishers, as serialized bytes (the fastest way rclpy publishes; 170,000 per
second with nobody listening). Each is a foreign sample the graph must reject or ignore
(stamped step 0, long answered; a /clock at 0 s; a joint command of step 0). With ``--after``
it starts once TEXT appears in the file ``--log`` (the plant's 'sim time 1.00 s', say). At the
end it prints one line: 'sent N in S s (R per second)'.
"""

import argparse
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.serialization import serialize_message

from nnref.core.signals import ReferencePoint
from nnref.lockstep.topics import (
    CLOCK,
    DESIRED_TRAJECTORY,
    JOINT_COMMAND,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.interface.messages import (
    clock_msg,
    joint_command_msg,
    joint_state_msg,
    MESSAGE_TYPES,
    StepClock,
    target_wrench_msg,
    trajectory_msg,
    wrench_msg,
)
from nnref.nodes.interface.qos import STEP_QOS

STAMP = StepClock(0.005).stamp(0)
MESSAGES = {
    JOINT_STATES: lambda: joint_state_msg(STAMP, (0.1, 1.0), (0.0, 0.0), (0.0, 0.0)),
    WRENCH: lambda: wrench_msg(STAMP, (20.0, 0.0)),
    DESIRED_TRAJECTORY: lambda: trajectory_msg(STAMP, ReferencePoint(0.5, 0.0)),
    REFERENCE_TRAJECTORY: lambda: trajectory_msg(STAMP, ReferencePoint(0.5, 0.0)),
    TARGET_WRENCH: lambda: target_wrench_msg(STAMP, 20.0),
    JOINT_COMMAND: lambda: joint_command_msg(STAMP, (0.0, 0.0)),
    CLOCK: lambda: clock_msg(STAMP),
}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('topic', choices=sorted(MESSAGES))
    parser.add_argument('seconds', type=float)
    parser.add_argument('--after')
    parser.add_argument('--log')
    ns = parser.parse_args()
    rclpy.init()
    node = Node('flood')
    publisher = node.create_publisher(MESSAGE_TYPES[ns.topic], ns.topic, STEP_QOS)
    msg = serialize_message(MESSAGES[ns.topic]())  # published as CDR bytes: the fastest rclpy has
    while ns.after:
        with open(ns.log) as f:
            if ns.after in f.read():
                break
        time.sleep(0.01)
    start = time.monotonic()
    sent = 0
    while time.monotonic() - start < ns.seconds:
        for _ in range(100):
            publisher.publish(msg)
        sent += 100
    elapsed = time.monotonic() - start
    print(f'sent {sent} in {elapsed:.2f} s ({sent / elapsed:.0f} per second)', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
