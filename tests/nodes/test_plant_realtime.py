"""Real-time plant: the 200 Hz clock starts only once the loop has answered step 0."""

import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from nnref.lockstep.topics import JOINT_COMMAND, JOINT_STATES
from nnref.nodes.interface.messages import joint_command_msg, StepClock
from nnref.nodes.interface.qos import STEP_QOS
from nnref.nodes.plant_node import PlantNode


def spin_for(executor, seconds, until=lambda: False):
    """Spin ``executor`` for at most ``seconds``; return True when ``until()`` came true."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if until():
            return True
        executor.spin_once(timeout_sec=0.01)
    return until()


def test_realtime_start_waits_for_the_command_of_step_0(ros_context, events_executor):
    """Step 0 is published and held (no integration) until its command arrives."""
    plant = PlantNode(context=ros_context, parameter_overrides=[
        Parameter('timing', value='realtime'), Parameter('duration', value=0.05)])
    loop = Node('loop', context=ros_context)
    steps = StepClock(plant.config.period)
    seen = []
    loop.create_subscription(JointState, JOINT_STATES,
                             lambda msg: seen.append(steps.index(msg.header.stamp)), STEP_QOS)
    commands = loop.create_publisher(JointState, JOINT_COMMAND, STEP_QOS)
    for node in (plant, loop):
        events_executor.add_node(node)
    try:
        assert spin_for(events_executor, 10.0, lambda: seen), 'step 0 was never published'
        # No answer for 0.3 s (60 periods): the plant waits at step 0 instead of running open.
        spin_for(events_executor, 0.3)
        assert set(seen) == {0}
        assert plant.plant.step_index == 0
        commands.publish(joint_command_msg(steps.stamp(0), (0.0, 0.0)))
        assert spin_for(events_executor, 5.0, plant.done.done), 'the clock never started'
        assert plant.plant.step_index == 10
        assert seen[-1] == 9 and sorted(set(seen)) == list(range(10))
        # Only step 0 was answered: every later cycle ran without its command, and counted it.
        assert plant.counters['missed_commands'] == 9
        # The tick timing of the 9 integrated cycles after the first, in /diagnostics.
        m = plant.measurements
        assert plant.period_errors.count == 9
        assert 0.0 <= m['period_error_p50_ms'] <= m['period_error_p99_ms']
        assert m['period_error_p99_ms'] <= m['period_error_max_ms'] < 1000.0
    finally:
        loop.destroy_node()
        plant.destroy_node()
