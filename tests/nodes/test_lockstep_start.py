"""A lockstep run starts with every endpoint matched: nodes join the step clock last."""

import time

from rclpy.node import Node

from nnref.lockstep.topics import ENDPOINTS, JOINT_STATES
from nnref.nodes.compensator_node import CompensatorNode
from nnref.nodes.controller_node import ControllerNode
from nnref.nodes.interface.messages import MESSAGE_TYPES
from nnref.nodes.interface.qos import STEP_QOS


def _spin(executor, seconds, until=lambda: False):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not until():
        executor.spin_once(timeout_sec=0.01)
    return until()


def test_a_node_subscribes_to_the_step_clock_once_it_hears_its_inputs(ros_context,
                                                                      events_executor):
    """The plant waits for /joint_states subscribers, so it waits until they hear the rest."""
    nodes = [ControllerNode(context=ros_context), CompensatorNode(context=ros_context)]
    source = Node('sources', context=ros_context)
    plant = source.create_publisher(MESSAGE_TYPES[JOINT_STATES], JOINT_STATES, STEP_QOS)
    for node in nodes + [source]:
        events_executor.add_node(node)
    try:
        assert not _spin(events_executor, 1.0, lambda: plant.get_subscription_count() > 0)
        inputs = {t for n in ('controller', 'compensator') for t in ENDPOINTS[n].subscribes}
        *first, last = sorted(inputs - {JOINT_STATES})
        for topic in first:
            source.create_publisher(MESSAGE_TYPES[topic], topic, STEP_QOS)
        # One input of each still unheard (the last in sorted order feeds both): not yet.
        assert not _spin(events_executor, 0.5, lambda: plant.get_subscription_count() > 0)
        source.create_publisher(MESSAGE_TYPES[last], last, STEP_QOS)
        assert _spin(events_executor, 10.0, lambda: plant.get_subscription_count() == 2)
    finally:
        for node in nodes + [source]:
            events_executor.remove_node(node)
            node.destroy_node()
