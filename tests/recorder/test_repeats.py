"""The recorder's repeat filter (``nnref.bag.repeats``), without ROS."""

import pytest

from nnref.bag.repeats import Repeats, STEP_TOPICS
from nnref.lockstep.topics import DIAGNOSTICS, JOINT_STATES, WRENCH


def test_a_step_message_received_again_is_a_repeat():
    repeats = Repeats()
    assert not repeats.repeated(JOINT_STATES, 5, b'step 5')
    assert repeats.repeated(JOINT_STATES, 5, b'step 5')
    assert not repeats.repeated(WRENCH, 5, b'step 5')  # each topic on its own
    assert repeats.count == 1


def test_other_bytes_under_a_written_stamp_are_not_hidden():
    repeats = Repeats()
    assert not repeats.repeated(JOINT_STATES, 5, b'first answer')
    assert not repeats.repeated(JOINT_STATES, 5, b'another answer')
    assert repeats.repeated(JOINT_STATES, 5, b'another answer')
    assert repeats.count == 1


def test_status_and_unstamped_messages_are_always_written():
    repeats = Repeats()
    assert DIAGNOSTICS not in STEP_TOPICS and JOINT_STATES in STEP_TOPICS
    for _ in range(2):
        assert not repeats.repeated(DIAGNOSTICS, 5, b'status')
        assert not repeats.repeated(JOINT_STATES, None, b'no stamp')
        assert not repeats.repeated('/foreign', 5, b'other')
    assert repeats.count == 0


def test_only_the_newest_stamps_are_remembered():
    repeats = Repeats(depth=3)
    for k in range(5):
        repeats.repeated(JOINT_STATES, k, b'x')
    assert repeats.repeated(JOINT_STATES, 4, b'x') and repeats.repeated(JOINT_STATES, 2, b'x')
    assert not repeats.repeated(JOINT_STATES, 0, b'x')  # forgotten: written again
    with pytest.raises(ValueError, match='depth'):
        Repeats(depth=0)
