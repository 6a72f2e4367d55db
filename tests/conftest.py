"""Shared pytest fixtures: DDS isolation and in-process ROS contexts."""

import os

# Isolate every test process from other ROS graphs on the machine before rclpy starts DDS.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)

import pytest  # noqa: E402


@pytest.fixture
def ros_context():
    """Yield a fresh, initialized rclpy Context and shut it down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def events_executor(ros_context):
    """Yield an EventsExecutor bound to the test's context, shut down afterwards."""
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor(context=ros_context)
    try:
        yield executor
    finally:
        executor.shutdown()
