"""A test's own node wired to a node under test: it publishes inputs and notes the outputs.

Everything goes over the node's topics (in one process, one context), so a test sees what the
graph would: no handler of the node is called and none of its private attributes is read.
"""

import time

from rclpy.node import Node

from nnref.nodes.interface.messages import MESSAGE_TYPES, StepClock
from nnref.nodes.interface.qos import STEP_QOS

STEPS = StepClock(0.005)


class Wiring:
    """Publishers of ``inputs``, and the steps seen on ``outputs`` ({topic: [step, ...]})."""

    def __init__(self, context, executor, inputs, outputs, nodes):
        """Create the test node; spin ``executor`` with it and ``nodes`` (the nodes tested)."""
        self.node = Node('wiring', context=context)
        self.executor = executor
        self.publishers = {topic: self.node.create_publisher(MESSAGE_TYPES[topic], topic,
                                                             STEP_QOS)
                           for topic in inputs}
        self.seen = {topic: [] for topic in outputs}
        self.subscriptions = [
            self.node.create_subscription(MESSAGE_TYPES[topic], topic, self._noter(topic),
                                          STEP_QOS) for topic in outputs]
        for node in (self.node, *nodes):
            executor.add_node(node)

    def _noter(self, topic):
        def note(msg):
            self.seen[topic].append(STEPS.index(msg.header.stamp))
        return note

    def publish(self, topic, msg):
        """Publish ``msg`` on ``topic``."""
        self.publishers[topic].publish(msg)

    def spin(self, seconds=10.0, until=lambda: False):
        """Spin until ``until()`` or ``seconds`` passed; return ``until()``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not until():
            self.executor.spin_once(timeout_sec=0.005)
        return until()

    def connected(self, subscribed, timeout=10.0):
        """Spin until every input publisher is matched by ``subscribed`` subscriptions."""
        return self.spin(timeout, lambda: all(p.get_subscription_count() >= subscribed
                                              for p in self.publishers.values())
                         and all(s.get_publisher_count() >= 1 for s in self.subscriptions))

    def destroy(self):
        """Destroy the test node."""
        self.node.destroy_node()
