"""The controller is sealed: its only inputs are its sensors, its reference and its target."""

import ast
import importlib.util
import pathlib
import time

from rclpy.node import Node

from nnref.nodes.controller_node import ControllerNode
from nnref.nodes.interface.messages import MESSAGE_TYPES

SENSOR_AND_REFERENCE_TOPICS = {'/joint_states', '/ft_sensor/wrench',
                               '/controller/reference_trajectory', '/controller/target_wrench'}
ALLOWED_INFRASTRUCTURE = {'/clock', '/parameter_events'}


def test_controller_subscriptions_read_from_the_graph(ros_context, events_executor):
    """The ROS graph shows exactly the sensor, reference and target subscriptions (+ clock)."""
    controller = ControllerNode(context=ros_context)
    observer = Node('observer', context=ros_context)
    # Its other inputs heard, the controller subscribes to /joint_states too (the lockstep
    # start: runtime.node.NnrefNode.subscribe).
    for topic in SENSOR_AND_REFERENCE_TOPICS - {'/joint_states'}:
        observer.create_publisher(MESSAGE_TYPES[topic], topic, 10)
    events_executor.add_node(controller)
    events_executor.add_node(observer)
    deadline = time.monotonic() + 10.0
    subs = set()
    while time.monotonic() < deadline:
        events_executor.spin_once(timeout_sec=0.05)
        subs = {name for name, _ in observer.get_subscriber_names_and_types_by_node(
            'controller', '/')}
        if SENSOR_AND_REFERENCE_TOPICS <= subs:
            break
    pubs = {name for name, _ in observer.get_publisher_names_and_types_by_node(
        'controller', '/')}
    controller.destroy_node()
    observer.destroy_node()
    assert SENSOR_AND_REFERENCE_TOPICS <= subs, subs
    assert subs - SENSOR_AND_REFERENCE_TOPICS <= ALLOWED_INFRASTRUCTURE, subs
    assert '/controller/joint_command' in pubs
    assert not any('compensator' in p or 'desired_trajectory' in p for p in subs | pubs)


def _nnref_imports(module_name, seen):
    """Return every nnref module imported, transitively, by ``module_name``."""
    if module_name in seen:
        return seen
    seen.add(module_name)
    spec = importlib.util.find_spec(module_name)
    tree = ast.parse(pathlib.Path(spec.origin).read_text())
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        for name in names:
            if name.startswith('nnref'):
                _nnref_imports(name, seen)
    return seen


def test_controller_code_imports_nothing_of_the_network_or_compensator():
    """Neither the controller node nor the sealed law reaches the network or compensator."""
    imported = _nnref_imports('nnref.nodes.controller_node', set())
    assert 'nnref.core.controller' in imported
    forbidden = {m for m in imported if 'network' in m or 'compensator' in m}
    assert not forbidden, forbidden
