"""The compensator node after an outage: it skips the steps the plant has passed, and waits.

The rule itself (which step is late, what an outage is, the clock check) is
tests/lockstep/test_lockstep_compensator.py; here the node runs it, fed over its topics.
"""

import pytest
from wiring import STEPS, Wiring

from nnref.core.signals import ReferencePoint
from nnref.lockstep.compensator import RESYNC_STEPS
from nnref.lockstep.topics import (
    CLOCK,
    DESIRED_TRAJECTORY,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.compensator_node import CompensatorNode
from nnref.nodes.interface.messages import (
    clock_msg,
    joint_state_msg,
    target_wrench_msg,
    trajectory_msg,
    wrench_msg,
)

RAW = ReferencePoint(x=0.505, y=0.0)
INPUTS = (JOINT_STATES, WRENCH, DESIRED_TRAJECTORY, TARGET_WRENCH, CLOCK)


@pytest.fixture
def cell(ros_context, events_executor):
    """Yield a lockstep compensator and the wiring that feeds it (its references noted)."""
    node = CompensatorNode(context=ros_context)
    wiring = Wiring(ros_context, events_executor, INPUTS, (REFERENCE_TRAJECTORY,), (node,))
    try:
        assert wiring.connected(1), 'the compensator did not subscribe to its inputs'
        yield node, wiring
    finally:
        wiring.destroy()
        node.destroy_node()


def feed(node, wiring, k, clock=True):
    """Deliver step k as the graph does: the clock and the joint state, then the rest."""
    stamp = STEPS.stamp(k)
    if clock:
        wiring.publish(CLOCK, clock_msg(stamp))
    wiring.publish(JOINT_STATES, joint_state_msg(stamp, (0.2, 1.9), (0.0, 0.0), (0.0, 0.0)))
    assert wiring.spin(until=lambda: node.sequence.seen == k), k
    wiring.publish(WRENCH, wrench_msg(stamp, (20.0, 0.0)))
    wiring.publish(DESIRED_TRAJECTORY, trajectory_msg(stamp, RAW))
    wiring.publish(TARGET_WRENCH, target_wrench_msg(stamp, 20.0))


def answered(node, wiring, steps):
    """Feed ``steps`` one after the other, each once the previous one was answered."""
    refs = wiring.seen[REFERENCE_TRAJECTORY]
    for k in steps:
        feed(node, wiring, k)
        assert wiring.spin(until=lambda k=k: refs and refs[-1] == k), (k, refs[-5:])


def test_lockstep_replayed_steps_are_skipped_and_learning_waits(cell):
    """Steps older than the sim clock are not answered; learning resumes RESYNC_STEPS later."""
    node, wiring = cell
    refs = wiring.seen[REFERENCE_TRAJECTORY]
    answered(node, wiring, range(5))  # a normal start: the clock follows the steps
    # The link comes back: the plant is at step 60 (its clock, best effort, arrives at
    # once) while the publishers replay steps 40..59 (reliable, in order).
    wiring.publish(CLOCK, clock_msg(STEPS.stamp(60)))
    assert wiring.spin(until=lambda: node.clock.step == 60)
    for k in range(40, 60):
        feed(node, wiring, k, clock=False)
    assert wiring.spin(until=lambda: node.counters['late_steps_skipped'] == 20)
    assert refs == list(range(5)), 'answered a step the plant had passed'
    # One publisher of /joint_states (the test's): the jump ahead is the plant's, and the
    # replayed steps are late.
    assert node.counters['joint_states_rejected_future'] == 0
    assert node.counters['resyncs'] == 1  # /joint_states jumped from 4 to 40
    # Current again: answered, but no learning for RESYNC_STEPS steps.
    before = node.compensator.network.weights()
    for k in range(60, 60 + RESYNC_STEPS):
        answered(node, wiring, [k])
        assert node.compensator.network.weights() == before, k
    answered(node, wiring, [70])
    assert node.compensator.network.weights() != before
    assert node.counters['late_steps_skipped'] == 20


def test_a_normal_lockstep_run_never_skips(cell):
    """With the clock at the step being answered, every step is answered and learned from.

    (15 steps: the fed state never moves, so the correction grows every step and would reach
    the envelope, whose saturation check then stops the learning, after about 20.)
    """
    node, wiring = cell
    weights = [node.compensator.network.weights()]
    for k in range(15):
        answered(node, wiring, [k])
        weights.append(node.compensator.network.weights())
    assert wiring.seen[REFERENCE_TRAJECTORY] == list(range(15))
    assert node.counters['late_steps_skipped'] == 0 and node.counters['resyncs'] == 0
    assert all(a != b for a, b in zip(weights[2:], weights[3:]))  # learned every step
