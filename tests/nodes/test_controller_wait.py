"""The lockstep reference timeout counts waiting, not time the machine stood still."""

from nnref.nodes import controller_node
from nnref.nodes.controller_node import ControllerNode


def test_a_stall_does_not_count_as_waiting_for_the_reference(ros_context):
    """A 1 s freeze counts WAIT_CREDIT; the timeout needs its full waiting in 2 ms checks."""
    node = ControllerNode(context=ros_context)
    try:
        clock = [100.0]
        node.wall_now = lambda: clock[0]
        calls = []

        def retry(k, required=None):
            if node._timed_out:
                calls.append(k)
        node.join.retry = retry
        node._waiting = (5, 0.0, clock[0])
        clock[0] += 1.0  # the process (or the whole machine) did not run for a second
        node._check_timeout()
        assert calls == []
        assert node._waiting[1] == controller_node.WAIT_CREDIT
        checks = 0
        while not calls and checks < 1000:
            clock[0] += 0.002
            node._check_timeout()
            checks += 1
        assert calls == [5]
        # The timeout's waiting: WAIT_CREDIT for the freeze, then 2 ms per check.
        expected = (node._timeout - controller_node.WAIT_CREDIT) / 0.002
        assert expected - 2 <= checks <= expected + 2, (checks, expected)
    finally:
        node.destroy_node()


def test_no_target_yet_waits_without_counting_misses(ros_context):
    """Step 0 with its reference but no target (matched late): wait, count nothing, then go.

    Found across two hosts: the first target was lost to a late match, the plant re-published
    step 0 after its resend timeout; meanwhile every 2 ms check took the step's reference,
    counted a miss and latched 'reference_lost' on a step never computed, and the run
    deviated from the core.
    """
    from nnref.core.model import TwoLinkArm
    from nnref.core.signals import ReferencePoint
    from nnref.lockstep.topics import JOINT_COMMAND
    from nnref.nodes.interface.messages import (
        joint_state_msg,
        target_wrench_msg,
        trajectory_msg,
        wrench_msg,
    )

    node = ControllerNode(context=ros_context)
    try:
        sent = []
        publisher = type('Pub', (), {'publish': lambda self, msg: sent.append(msg)})
        node.out[JOINT_COMMAND] = publisher()
        stamp = node.steps.stamp(0)
        node._on_joint_state(joint_state_msg(stamp, (0.2, 1.9), (0.0, 0.0), (0.0, 0.0)))
        node.on_wrench(wrench_msg(stamp, (0.0, 0.0)))
        x, y = TwoLinkArm(node.config.model.rigid_body).forward_kinematics((0.2, 1.9))
        node._on_reference(trajectory_msg(stamp, ReferencePoint(x=float(x), y=float(y))))
        for _ in range(50):  # what each 2 ms check does once the reference timeout is over
            node._timed_out = True
            node.join.retry(0, required=controller_node.SENSORS)
            node._timed_out = False
        guard = node.supervisor.guard
        assert sent == [] and node.last_step == -1
        assert guard.held == 0 and not guard.lost and guard.has(0)
        node._on_target(target_wrench_msg(stamp, 20.0))
        assert len(sent) == 1 and node.last_step == 0 and guard.held == 0
    finally:
        node.destroy_node()
