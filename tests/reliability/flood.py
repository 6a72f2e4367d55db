"""A foreign participant that floods one input of the graph (run as its own process).

``python flood.py TOPIC SECONDS [--rate R] [--after TEXT --log FILE]`` publishes messages of
the topic's interface type on TOPIC as fast as it can (at most R per second) for SECONDS:
reliable and keep_last(100) like the graph's own publishers, as serialized bytes (the fastest
way rclpy publishes; 170,000 per second with nobody listening). Each is a foreign sample the
graph must reject or ignore (stamped step 0, long answered; a /clock at 0 s; a joint command of
step 0). With ``--after`` it starts once TEXT appears in the file ``--log`` (the plant's 'sim
time 1.00 s', say). At the end it prints one line: 'sent N in S s (R per second)'.
"""

import argparse
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.serialization import serialize_message

from nnref.bench.messaging_floor import sample_messages
from nnref.nodes.interface.messages import MESSAGE_TYPES, StepClock
from nnref.nodes.interface.qos import STEP_QOS

MESSAGES = sample_messages(StepClock(0.005).stamp(0))
"""A message of step 0 for every step topic: stamped long before the flood starts."""


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('topic', choices=sorted(MESSAGES))
    parser.add_argument('seconds', type=float)
    parser.add_argument('--rate', type=float, default=float('inf'))
    parser.add_argument('--after')
    parser.add_argument('--log')
    ns = parser.parse_args()
    rclpy.init()
    node = Node('flood')
    publisher = node.create_publisher(MESSAGE_TYPES[ns.topic], ns.topic, STEP_QOS)
    msg = serialize_message(MESSAGES[ns.topic])  # published as CDR bytes: the fastest rclpy has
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
        ahead = sent / ns.rate - (time.monotonic() - start)
        if ahead > 0.0:
            time.sleep(ahead)
    elapsed = time.monotonic() - start
    print(f'sent {sent} in {elapsed:.2f} s ({sent / elapsed:.0f} per second)', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
