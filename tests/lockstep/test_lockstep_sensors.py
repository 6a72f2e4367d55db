"""The sensor sequence rule (no rclpy): restarts, backward and far-future steps, confirmation."""

from nnref.lockstep.join import READ_BEHIND
from nnref.lockstep.sensors import CONFIRM_STEPS, INPUT_LEAD, RESTART_SILENCE, SensorSequence


def one():
    return 1


def two():
    return 2


def run(steps, now=0.0, publishers=one):
    """Offer ``steps`` at ``now``; return the sequence and what each step got (None: accepted)."""
    sequence = SensorSequence()
    verdicts = [judge(sequence, k, now, publishers) for k in steps]
    return sequence, verdicts


def judge(sequence, k, now, publishers=one):
    sequence.heard(now)
    reason = sequence.problem(k, publishers)
    if reason is None:
        sequence.accept(k)
    return reason


def test_the_first_step_opens_the_sequence_and_the_next_or_the_same_continue_it():
    sequence, verdicts = run([5, 6, 6, 7])
    assert verdicts == [None] * 4 and sequence.seen == 7 and sequence.gap is None


def test_a_step_back_is_backward_unless_a_plant_restarts_at_step_0_after_a_silence():
    sequence, verdicts = run([10, 11, 3, 0])
    assert verdicts == [None, None, 'backward', 'backward'] and sequence.seen == 11
    # Step 0 again once /joint_states was silent for RESTART_SILENCE: a restarted plant.
    assert judge(sequence, 0, RESTART_SILENCE) is None and sequence.seen == 0
    # A step back within the silence (a second plant publishing beside the first) is not.
    sequence, _ = run([10, 11])
    assert judge(sequence, 0, RESTART_SILENCE / 2) == 'backward'
    # Only step 0 can be a restart.
    assert judge(sequence, 3, 10 * RESTART_SILENCE) == 'backward'


def test_a_flood_of_step_0_beside_a_running_plant_is_never_a_restart():
    """Every sample heard breaks the silence, rejected or not, however late the plant's come.

    (A node behind a foreign flood reads the plant's samples more than RESTART_SILENCE apart;
    measured: counting only accepted samples took a flooded step 0 for a restart.)
    """
    sequence, _ = run([0, 1, 2])
    now = 0.0
    for _ in range(1000):  # 1 s of foreign step-0 samples, one per ms: no plant sample
        now += 0.001
        assert judge(sequence, 0, now) == 'backward'
    assert sequence.seen == 2


def test_a_step_ahead_with_one_publisher_is_the_plants_gap():
    """Lost steps (an outage) or a plant with another period: accepted, the gap reported."""
    sequence, verdicts = run([0, 1, 40, 41])
    assert verdicts == [None] * 4
    sequence = SensorSequence()
    for k in (0, 1):
        judge(sequence, k, 0.0)
    assert sequence.problem(40, one) is None
    assert sequence.accept(40) == (1, 40) and sequence.gap == (1, 40)
    sequence.accept(41)
    assert sequence.gap is None


def test_with_a_second_publisher_a_far_step_needs_confirming_steps():
    """A single foreign stamp ahead never moves the sequence; CONFIRM_STEPS in a row do."""
    sequence, _ = run([0, 1])
    assert [judge(sequence, k, 0.0, two) for k in (100000, 2)] == ['future', None]
    assert sequence.seen == 2
    verdicts = [judge(sequence, 50 + i, 0.0, two) for i in range(CONFIRM_STEPS)]
    assert verdicts == ['future'] * (CONFIRM_STEPS - 1) + [None]
    assert sequence.seen == 50 + CONFIRM_STEPS - 1 and sequence.gap is not None
    # An interrupted confirmation starts again.
    sequence, _ = run([0])
    assert [judge(sequence, k, 0.0, two) for k in (30, 1, 31, 32)] == ['future', None,
                                                                        'future', 'future']


def test_the_publisher_count_is_asked_only_for_a_step_far_ahead():
    asked = []

    def publishers():
        asked.append(True)
        return 1
    sequence, _ = run([0, 1, 1, 2, 0], publishers=publishers)
    assert asked == []
    judge(sequence, 9, 0.0, publishers)
    assert asked == [True]


def test_an_input_ahead_of_the_newest_joint_state_by_more_than_the_lead():
    sequence = SensorSequence()
    assert not sequence.ahead(1000)  # nothing accepted yet: nothing to judge by
    judge(sequence, 7, 0.0)
    assert not sequence.ahead(7 + INPUT_LEAD) and sequence.ahead(8 + INPUT_LEAD)


def test_a_step_far_behind_is_backward_whatever_it_holds_unless_a_restart():
    """What ``behind`` says needs no reading of the sample (a flood of old ones costs little)."""
    sequence, _ = run([0, 1, 2])
    assert not sequence.behind(0)  # nothing is far behind yet
    for k in range(3, 40):
        judge(sequence, k, 0.0)
    sequence.heard(0.1)
    assert sequence.behind(39 - READ_BEHIND - 1) and sequence.behind(0)
    assert not sequence.behind(39 - READ_BEHIND)  # near: read it, judged as usual
    sequence.heard(0.1 + RESTART_SILENCE)
    assert not sequence.behind(0)  # a restarted plant's step 0: read it
    assert not SensorSequence().behind(0)
