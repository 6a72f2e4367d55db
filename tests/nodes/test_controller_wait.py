"""The controller node holds after its lockstep wait, and never before a first target.

The rule itself (waiting counted on checks, a stall of the process is no waiting, the held
timeout, when a step may be computed) is tests/lockstep/test_lockstep_controller.py; here the
node runs it, fed over its topics.
"""

from rclpy.parameter import Parameter
from wiring import STEPS, Wiring

from nnref.core.model import TwoLinkArm
from nnref.core.signals import ReferencePoint
from nnref.lockstep.topics import (
    JOINT_COMMAND,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.controller_node import ControllerNode
from nnref.nodes.interface.messages import (
    joint_state_msg,
    target_wrench_msg,
    trajectory_msg,
    wrench_msg,
)

Q = (0.2, 1.9)
TIMEOUT = 0.05


def controller(ros_context, events_executor):
    """Return a lockstep controller with a short reference timeout and its wiring."""
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('lockstep.reference_timeout', value=TIMEOUT)])
    wiring = Wiring(ros_context, events_executor, (WRENCH, REFERENCE_TRAJECTORY, TARGET_WRENCH,
                                                   JOINT_STATES), (JOINT_COMMAND,), (node,))
    assert wiring.connected(1), 'the controller did not subscribe to its inputs'
    x, y = TwoLinkArm(node.config.model.rigid_body).forward_kinematics(Q)
    return node, wiring, ReferencePoint(x=float(x), y=float(y))


def sensors(wiring, k):
    stamp = STEPS.stamp(k)
    wiring.publish(WRENCH, wrench_msg(stamp, (0.0, 0.0)))
    wiring.publish(JOINT_STATES, joint_state_msg(stamp, Q, (0.0, 0.0), (0.0, 0.0)))


def test_a_missing_reference_is_held_after_the_wait(ros_context, events_executor):
    node, wiring, point = controller(ros_context, events_executor)
    try:
        commands = wiring.seen[JOINT_COMMAND]
        wiring.publish(REFERENCE_TRAJECTORY, trajectory_msg(STEPS.stamp(0), point))
        wiring.publish(TARGET_WRENCH, target_wrench_msg(STEPS.stamp(0), 20.0))
        sensors(wiring, 0)
        assert wiring.spin(until=lambda: commands == [0])
        assert node.supervisor.guard.held == 0
        sensors(wiring, 1)  # no reference, no target of step 1: held after the wait
        assert wiring.spin(until=lambda: commands == [0, 1])
        assert node.supervisor.guard.held == 1 and node.report()['references_held'] == 1
        assert 'reference_late' in node.faults
    finally:
        wiring.destroy()
        node.destroy_node()


def test_no_target_yet_waits_without_counting_misses(ros_context, events_executor):
    """Step 0 with its reference but no target (matched late): wait, count nothing, then go.

    Found across two hosts: the first target was lost to a late match, the plant re-published
    step 0 after its resend timeout; meanwhile every check took the step's reference, counted a
    miss and latched 'reference_lost' on a step never computed, and the run deviated from the
    core.
    """
    node, wiring, point = controller(ros_context, events_executor)
    try:
        commands = wiring.seen[JOINT_COMMAND]
        wiring.publish(REFERENCE_TRAJECTORY, trajectory_msg(STEPS.stamp(0), point))
        sensors(wiring, 0)
        guard = node.supervisor.guard
        assert wiring.spin(until=lambda: guard.has(0))
        wiring.spin(40 * TIMEOUT)  # the wait is long over: nothing valid to hold, nothing done
        assert commands == [] and node.last_step == -1
        assert guard.held == 0 and not guard.lost and guard.has(0)
        wiring.publish(TARGET_WRENCH, target_wrench_msg(STEPS.stamp(0), 20.0))
        assert wiring.spin(until=lambda: commands == [0])
        assert node.last_step == 0 and guard.held == 0
    finally:
        wiring.destroy()
        node.destroy_node()
