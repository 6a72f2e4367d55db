"""A lightweight subscriber that logs the wall-clock receive time of every /joint_states.

``python -m nnref.bench.timing_probe --output FILE [--topic T] [--max-seconds S]`` writes one
line per message, ``<monotonic receive ns> <header stamp ns>``, when it is stopped (SIGINT or
SIGTERM) or after ``--max-seconds``. In real-time mode the plant publishes /joint_states once
per wall-clock cycle, so the receive intervals are the cycle periods as another process sees
them: the plant timer's jitter plus transport and executor latency (an upper bound of the
plant's own period error).
"""

import argparse
import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from nnref.lockstep.topics import JOINT_STATES, TIMING_PROBE
from nnref.nodes.interface.qos import STEP_QOS


class TimingProbe(Node):
    """Stores (receive ns, stamp ns) of each message."""

    def __init__(self, topic):
        """Subscribe with the interface QoS."""
        super().__init__(TIMING_PROBE)
        self.rows = []
        self.create_subscription(JointState, topic, self._on_message, STEP_QOS)

    def _on_message(self, msg):
        now = time.monotonic_ns()
        self.rows.append((now, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))


def main(args=None):
    """Run until stopped or --max-seconds, then write the file."""
    parser = argparse.ArgumentParser(prog='python -m nnref.bench.timing_probe')
    parser.add_argument('--output', required=True)
    parser.add_argument('--topic', default=JOINT_STATES)
    parser.add_argument('--max-seconds', type=float, default=600.0)
    ns = parser.parse_args(args)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    node = TimingProbe(ns.topic)
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + ns.max_seconds
    try:
        while not stop and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        with open(ns.output, 'w', encoding='utf-8') as f:
            f.writelines(f'{a} {b}\n' for a, b in node.rows)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
