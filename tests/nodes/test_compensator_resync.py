"""The compensator node after an outage: it skips the steps the plant has passed, and waits."""

import pytest

from nnref.core.signals import ReferencePoint
from nnref.lockstep.topics import CORRECTION, REFERENCE_TRAJECTORY
from nnref.nodes.compensator_node import CompensatorNode
from nnref.nodes.interface.messages import (
    clock_msg,
    joint_state_msg,
    StepClock,
    target_wrench_msg,
    trajectory_msg,
    wrench_msg,
)

STEPS = StepClock(0.005)
RAW = ReferencePoint(x=0.505, y=0.0)


class _Recorder:
    def __init__(self):
        self.published = []

    def publish(self, msg):
        self.published.append(STEPS.index(msg.header.stamp))


def _feed(node, k):
    """Deliver the four inputs of step k, as the graph sends them (joint state first)."""
    stamp = STEPS.stamp(k)
    node._on_joint_state(joint_state_msg(stamp, (0.2, 1.9), (0.0, 0.0), (0.0, 0.0)))
    node.on_wrench(wrench_msg(stamp, (20.0, 0.0)))
    node._on_desired(trajectory_msg(stamp, RAW))
    node._on_target(target_wrench_msg(stamp, 20.0))


def _set_clock(node, k):
    """Deliver the plant's /clock message of step k to the node."""
    node._on_clock(clock_msg(STEPS.stamp(k)))


@pytest.fixture
def node(ros_context):
    """Yield a lockstep compensator whose publishers only note the steps answered."""
    made = CompensatorNode(context=ros_context)
    made.out[REFERENCE_TRAJECTORY], made.out[CORRECTION] = _Recorder(), _Recorder()
    try:
        yield made
    finally:
        made.destroy_node()


def test_lockstep_replayed_steps_are_skipped_and_learning_waits(node):
    """Steps older than the sim clock are not answered; learning resumes RESYNC_STEPS later."""
    refs = node.out[REFERENCE_TRAJECTORY]
    for k in range(5):  # a normal start: the clock follows the steps
        _set_clock(node, k)
        _feed(node, k)
    assert refs.published == list(range(5))
    # The link comes back: the plant is at step 60 (its clock, best effort, arrives at
    # once) while the publishers replay steps 40..59 (reliable, in order).
    _set_clock(node, 60)
    for k in range(40, 60):
        _feed(node, k)
    assert refs.published == list(range(5)), 'answered a step the plant had passed'
    # One publisher of /joint_states (here none: the test feeds the node): the jump ahead is
    # the plant's, and the replayed steps are late.
    assert node.counters['joint_states_rejected_future'] == 0
    assert node.counters['late_steps_skipped'] == 20
    assert node.counters['resyncs'] == 1  # /joint_states jumped from 4 to 40
    # Current again: answered, but no learning for RESYNC_STEPS steps.
    before = node.compensator.network.weights()
    for k in range(60, 60 + node.RESYNC_STEPS):
        _set_clock(node, k)
        _feed(node, k)
        assert node.compensator.network.weights() == before, k
    assert refs.published[5:] == list(range(60, 60 + node.RESYNC_STEPS))
    _set_clock(node, 70)
    _feed(node, 70)
    assert node.compensator.network.weights() != before
    assert node.counters['late_steps_skipped'] == 20


def test_a_normal_lockstep_run_never_skips(node):
    """With the clock at the step being answered, every step is answered and learned from.

    (15 steps: the fed state never moves, so the correction grows every step and would reach
    the envelope, whose saturation check then stops the learning, after about 20.)
    """
    refs = node.out[REFERENCE_TRAJECTORY]
    weights = [node.compensator.network.weights()]
    for k in range(15):
        _set_clock(node, k)
        _feed(node, k)
        weights.append(node.compensator.network.weights())
    assert refs.published == list(range(15))
    assert node.counters['late_steps_skipped'] == 0 and node.counters['resyncs'] == 0
    assert all(a != b for a, b in zip(weights[2:], weights[3:]))  # learned every step

