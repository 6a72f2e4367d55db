"""The step join: per-step buffer, repeated steps answered, time jumps, pruning (no rclpy)."""

import pytest

from nnref.lockstep.join import READ_BEHIND, StepJoin


class Node:
    """A node that answers a step with the sum of its inputs, once all are in."""

    def __init__(self, required=None, keep='last'):
        self.published, self.jumped = [], []
        self.join = StepJoin(('lead', 'a', 'b'), self.compute, self.published.append,
                             jump=self.jump, required=required, keep=keep)

    def compute(self, k, values):
        if None in values.values():
            return
        self.join.answer(k, (k, sum(values.values())))

    def jump(self, k, last):
        self.jumped.append((k, last, self.join.last_step))


def test_a_step_is_answered_once_all_inputs_are_in_whatever_their_order():
    node = Node()
    node.join.offer('b', 0, 3)
    node.join.offer('lead', 0, 1)
    assert node.published == []
    node.join.offer('a', 0, 2)
    assert node.published == [(0, 6)] and node.join.last_step == 0
    node.join.offer('a', 0, 20)  # late: the step is done
    assert node.published == [(0, 6)]


def test_a_repeated_lead_is_answered_again_with_the_same_answer():
    """The plant re-published step k: the answer goes out once more, per repeat."""
    node = Node()
    for name in ('lead', 'a', 'b'):
        node.join.offer(name, 0, 1)
    node.join.offer('lead', 0, 1)
    node.join.offer('lead', 0, 1)
    assert node.published == [(0, 3)] * 3 and node.join.repeats == 2
    node.join.offer('a', 0, 1)  # only the lead counts as a repeat
    assert node.join.repeats == 2


def test_a_time_jump_drops_everything_and_starts_again():
    node = Node()
    for k in range(3):
        for name in ('lead', 'a', 'b'):
            node.join.offer(name, k, 1)
    node.join.offer('a', 3, 1)  # buffered for the old run
    node.join.offer('lead', 0, 5)
    # The node hears of the jump before the buffers are dropped (its last step still known).
    assert node.jumped == [(0, 2, 2)] and node.join.jumps == 1
    assert node.join.last_step == -1 and node.join.newest == 0
    node.join.offer('a', 0, 1)
    node.join.offer('b', 0, 1)
    assert node.published[-1] == (0, 7)
    node.join.offer('lead', 3, 1)
    node.join.offer('b', 3, 1)
    assert node.published[-1] == (0, 7)  # the old run's sample of step 3 is gone


def test_completing_a_step_prunes_older_samples():
    node = Node(required=('lead', 'a'))
    node.join.offer('b', 1, 10)
    node.join.offer('b', 2, 20)
    node.join.offer('lead', 2, 1)
    node.join.offer('a', 2, 1)
    assert node.published == [(2, 22)]
    assert node.join.latest('b') == (2, 20)
    node.join.offer('b', 1, 10)  # older than the last answered step: dropped
    assert node.join.latest('b') == (2, 20)


def test_required_inputs_and_retry():
    """The step is computed once the required inputs are in; it may decline, and be retried."""
    node = Node(required=('lead',))
    node.join.offer('lead', 0, 1)
    assert node.published == []  # compute declined: a, b missing
    node.join.offer('a', 0, 1)
    node.join.offer('b', 0, 1)
    assert node.published == [(0, 3)]
    node.join.retry(0)  # done: nothing more
    assert node.published == [(0, 3)]


@pytest.mark.parametrize('keep, expected', [('last', 12), ('first', 3)])
def test_a_second_sample_of_a_step(keep, expected):
    """keep='first': the first (valid) sample of a step wins; 'last' replaces it."""
    node = Node(required=('lead', 'a', 'b'), keep=keep)
    node.join.offer('lead', 0, 1)
    node.join.offer('a', 0, 1)
    node.join.offer('lead', 0, 10)
    node.join.offer('b', 0, 1)
    assert node.published == [(0, expected)]


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='keep must be one of'):
        StepJoin(('a',), None, None, keep='random')
    with pytest.raises(ValueError, match='required inputs'):
        StepJoin(('a',), None, None, required=('b',))


def test_a_sample_far_behind_the_last_answered_step_is_behind():
    node = Node()
    assert not node.join.behind(0)  # nothing answered yet
    for k in range(30):
        for name in ('lead', 'a', 'b'):
            node.join.offer(name, k, 1)
    assert node.join.last_step == 29
    assert node.join.behind(29 - READ_BEHIND - 1) and not node.join.behind(29 - READ_BEHIND)
