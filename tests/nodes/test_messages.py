"""Messages refilled in place are the messages built anew (the bags stay the same)."""

import random

from rclpy.serialization import deserialize_message, serialize_message

from nnref.core.signals import ReferencePoint
from nnref.lockstep.topics import INTERFACE_TYPES
from nnref.nodes.interface import messages
from nnref.nodes.interface.messages import MESSAGE_TYPES, StepClock


def _builders(rng):
    def v():
        return rng.uniform(-10.0, 10.0)
    point = ReferencePoint(v(), v(), v(), v(), v(), v())
    return {
        'clock': lambda s, into=None: messages.clock_msg(s, into),
        'joint_state': lambda s, into=None: messages.joint_state_msg(
            s, (v(), v()), (v(), v()), (v(), v()), into),
        'joint_command': lambda s, into=None: messages.joint_command_msg(s, (v(), v()), into),
        'wrench': lambda s, into=None: messages.wrench_msg(s, (v(), v()), into),
        'target': lambda s, into=None: messages.target_wrench_msg(s, v(), into),
        'correction': lambda s, into=None: messages.correction_msg(s, v(), v(), into),
        'trajectory': lambda s, into=None: messages.trajectory_msg(s, point, into),
    }


def test_a_refilled_message_serializes_like_a_new_one():
    """Every *_msg with ``into`` gives the message built anew, also once serialized.

    (The CDR bytes themselves are not compared: the serializer leaves padding uninitialized.)
    """
    steps = StepClock(0.005)
    for name in _builders(random.Random(0)):
        kept = None
        for k in (0, 1, 250, 123456):
            fresh = _builders(random.Random(k))[name](steps.stamp(k))
            kept = _builders(random.Random(k))[name](steps.stamp(k), kept)
            assert kept == fresh, (name, k)
            assert deserialize_message(serialize_message(kept), type(fresh)) == fresh


def test_message_types_are_the_interface_types():
    """MESSAGE_TYPES holds the classes that topics.INTERFACE_TYPES names."""
    assert {topic: f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'
            for topic, cls in MESSAGE_TYPES.items()} == INTERFACE_TYPES


def test_step_clock_round_trip():
    steps = StepClock(0.005)
    for k in (0, 1, 199, 200, 10**7):
        assert steps.locate(steps.stamp(k)) == (k, 0)
    assert steps.stamp(3) is steps.stamp(3)  # the last stamp is reused
