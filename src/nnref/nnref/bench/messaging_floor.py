"""The messaging floor of the lockstep graph: the same topics, with nodes that compute nothing.

The nodes of the graph's wiring (``lockstep.topics.ENDPOINTS``: plant, trajectory, compensator,
controller), with their names, message types, QoS, subscriptions and sim-time (/clock)
subscriptions, exchange the messages of one lockstep step in the same order, but every callback
only counts and re-publishes a message built once. What a
step costs here is what rclpy and the middleware cost for the graph's interface on this machine:
the in-process graph cannot be faster than this, whatever its nodes compute.
"""

import time

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from nnref.core.signals import ReferencePoint
from nnref.lockstep.topics import (
    CLOCK,
    CORRECTION,
    DESIRED_TRAJECTORY,
    ENDPOINTS,
    JOINT_COMMAND,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    STEP_CLOCK,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.interface.messages import (
    clock_msg,
    correction_msg,
    joint_command_msg,
    joint_state_msg,
    MESSAGE_TYPES,
    StepClock,
    target_wrench_msg,
    trajectory_msg,
    wrench_msg,
)
from nnref.nodes.interface.qos import STEP_QOS
from nnref.nodes.runtime.main import frozen_heap

PERIOD = 0.005


class _Relay(Node):
    """Publishes ``outputs`` once ``len(inputs)`` messages of one step have arrived."""

    def __init__(self, name, inputs, outputs, context):
        super().__init__(name, context=context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self._outputs = [(self.create_publisher(type(msg), topic, STEP_QOS), msg)
                         for topic, msg in outputs]
        self._needed, self._seen = len(inputs), 0
        for topic, kind in inputs:
            self.create_subscription(kind, topic, self._on_input, STEP_QOS)

    def _on_input(self, _msg):
        self._seen += 1
        if self._seen == self._needed:
            self._seen = 0
            self.fire()

    def fire(self):
        """Publish every output message."""
        for publisher, msg in self._outputs:
            publisher.publish(msg)


def sample_messages(stamp):
    """Return {topic: a message of one step} for every step topic of the graph."""
    point = ReferencePoint(0.5, 0.0)
    return {CLOCK: clock_msg(stamp),
            JOINT_STATES: joint_state_msg(stamp, (0.1, 0.2), (0.0, 0.0), (0.0, 0.0)),
            WRENCH: wrench_msg(stamp, (20.0, 0.0)), TARGET_WRENCH: target_wrench_msg(stamp, 20.0),
            DESIRED_TRAJECTORY: trajectory_msg(stamp, point),
            CORRECTION: correction_msg(stamp, 0.0, 0.0),
            REFERENCE_TRAJECTORY: trajectory_msg(stamp, point),
            JOINT_COMMAND: joint_command_msg(stamp, (0.0, 0.0))}


def run_floor(steps=1000, timeout=60.0):
    """Return the wall time [s] of ``steps`` lockstep steps through the no-op graph.

    The relays are the nodes of ``ENDPOINTS`` (the compensated graph), each with the
    subscriptions and publishers (in order) the graph's node has.
    """
    messages = sample_messages(StepClock(PERIOD).stamp(1))
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        nodes = [_Relay(name, [(topic, MESSAGE_TYPES[topic]) for topic in ends.subscribes],
                        [(topic, messages[topic]) for topic in ends.publishes], context)
                 for name, ends in ENDPOINTS.items()]
        plant = nodes[0]
        clock_subscribers = sum(STEP_CLOCK in ends.subscribes for ends in ENDPOINTS.values())
        executor = EventsExecutor(context=context)
        for node in nodes:
            executor.add_node(node)
        done = [0]
        fire = plant.fire

        def count_and_fire():
            done[0] += 1
            if done[0] < steps:
                fire()
        plant.fire = count_and_fire
        deadline = time.perf_counter() + timeout
        while (plant.count_subscribers(STEP_CLOCK) < clock_subscribers
               and time.perf_counter() < deadline):
            executor.spin_once(timeout_sec=0.01)
        with frozen_heap():  # as the graph runs (runtime.main.frozen_heap)
            start = time.perf_counter()
            fire()
            while done[0] < steps and time.perf_counter() < deadline:
                executor.spin_once(timeout_sec=0.1)
            wall = time.perf_counter() - start
        if done[0] < steps:
            raise TimeoutError(f'messaging floor: {done[0]} of {steps} steps in {timeout} s')
        executor.shutdown()
        return wall
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
