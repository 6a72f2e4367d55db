"""The compensator's late-step skip, resync and clock check (no rclpy)."""

from nnref.lockstep.compensator import CLOCK_LEAD, LateSteps, PlantClock, STALE_STEPS


def test_lockstep_skips_a_step_the_plant_has_passed_once_and_pauses_learning():
    rule = LateSteps(lockstep=True)
    assert rule.late_pauses_learning
    assert rule.skip(5, newest=5, clock=5) is None  # the plant is at step 5: answer it
    assert rule.skip(5, newest=6, clock=-1) is None  # one joint state ahead may be foreign
    # The link comes back: the plant is at step 60 (its clock) while steps 40.. replay.
    assert [rule.skip(k, newest=k, clock=60) for k in (40, 41)] == ['late', 'late']
    assert rule.skip(40, newest=41, clock=60) == 'skipped'  # counted once
    assert rule.skip(60, newest=60, clock=60) is None
    assert rule.skip(41, newest=43, clock=-1) == 'skipped'
    rule.reset()  # a restarted plant: a new run
    assert rule.skip(3, newest=3, clock=-1) is None


def test_real_time_answers_up_to_stale_steps_behind_and_keeps_learning():
    rule = LateSteps(lockstep=False)
    assert not rule.late_pauses_learning
    assert rule.skip(100 - STALE_STEPS, newest=101, clock=100) is None
    assert rule.skip(99 - STALE_STEPS, newest=101, clock=100) == 'late'


def test_an_outage_is_missing_steps_and_in_real_time_also_a_silence():
    """In lockstep a silence of the inputs (a node stopped for a while) is no outage."""
    lockstep, realtime = LateSteps(lockstep=True), LateSteps(lockstep=False)
    for rule in (lockstep, realtime):
        assert rule.outage(41, last=4, gap=True, silent=False)
        assert not rule.outage(5, last=4, gap=False, silent=False)
        assert not rule.outage(0, last=-1, gap=True, silent=True)  # nothing answered yet
        assert not rule.outage(4, last=4, gap=True, silent=True)  # a repeat, not new
    assert not lockstep.outage(5, last=4, gap=False, silent=True)
    assert realtime.outage(5, last=4, gap=False, silent=True)


def test_the_clock_is_taken_when_plausible():
    clock = PlantClock()
    assert clock.step == -1
    assert clock.offer(-100, 0, lambda: -20000, newest=10) == 'invalid'
    assert clock.offer(1, 1_000_000_000, lambda: 400, newest=10) == 'invalid'
    asked = []

    def index():
        asked.append(True)
        return 10 + CLOCK_LEAD + 1
    assert clock.offer(0, 0, index, newest=10) == 'future' and asked == [True]
    assert clock.step == -1
    assert clock.offer(0, 0, lambda: 10 + CLOCK_LEAD, newest=10) is None
    assert clock.step == 10 + CLOCK_LEAD
    assert clock.offer(0, 0, lambda: CLOCK_LEAD, newest=None) is None  # no joint state yet
    clock.reset()
    assert clock.step == -1
