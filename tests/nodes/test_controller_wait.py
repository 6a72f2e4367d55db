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
