"""The plant's start, re-publication, recorder pace and real-time cycles (no rclpy)."""

import pytest

from nnref.lockstep.plant import (
    Cycles,
    LATE_CYCLE,
    RECORDER_LEAD,
    RecorderPace,
    Resend,
    RESEND_CREDIT,
    Start,
)
from nnref.lockstep.topics import REPLAY_DEPTH

NEEDED = ('recorder', 'controller', 'trajectory')


def test_the_plant_starts_only_when_every_named_subscriber_is_there():
    """A foreign passive subscriber does not stand in for the recorder (issue 19 item 2)."""
    start = Start(NEEDED, delay=0.0)
    foreign = ['controller', 'trajectory', 'listener']
    assert start.missing(foreign) == ['recorder']
    assert not start.ready(0.0, foreign, matched=3, commanders=1)
    everyone = foreign + ['recorder']
    assert start.ready(0.1, everyone, matched=4, commanders=1)


def test_every_subscription_the_graph_names_must_be_matched_and_someone_commands():
    start = Start(NEEDED, delay=0.0)
    names = ['recorder', 'controller', 'trajectory', '_NODE_NAME_UNKNOWN_']
    assert not start.ready(0.0, names, matched=3, commanders=1)  # one not matched yet
    assert not start.ready(0.0, names, matched=4, commanders=0)
    assert start.ready(0.0, names, matched=4, commanders=1)


def test_a_name_given_twice_needs_two_subscriptions():
    start = Start(('compensator', 'compensator', 'controller'), delay=0.0)
    assert start.missing(['compensator', 'controller']) == ['compensator']
    assert start.missing(['controller', 'compensator', 'compensator']) == []


def test_the_start_delay_runs_from_the_moment_everyone_is_there():
    start = Start(NEEDED, delay=1.0)
    names = list(NEEDED)
    assert not start.ready(9.0, names[:2], 2, 1) and start.since is None
    assert not start.ready(10.0, names, 3, 1)
    assert start.since == 10.0  # the plant logs READY_MARK: the scripts set SCHED_FIFO now
    assert not start.ready(10.9, names, 3, 1)
    assert not start.ready(11.0, names[:2], 2, 1)  # one went away: the delay starts again
    assert start.since is None
    assert not start.ready(11.5, names, 3, 1)
    assert start.ready(12.5, names, 3, 1) and start.since == 11.5


def waits(resend, start, acked, subscribers, n=1000, period=0.005):
    """Check every ``period`` from ``start``; return (checks, verdict) of the first verdict."""
    for i in range(1, n + 1):
        verdict = resend.check(start + i * period, lambda: acked, subscribers)
        if verdict is not None:
            return i, verdict
    return None


def test_a_step_is_published_again_when_every_subscriber_has_had_it_a_whole_wait():
    """The answer was lost (every subscriber acknowledged, no command a wait later): resend."""
    resend = Resend(timeout=1.0)
    resend.published(0.0, 3)
    checks, verdict = waits(resend, 0.0, acked=True, subscribers=3)
    assert verdict == 'answering' and checks == pytest.approx(1.0 / 0.005, abs=1)
    checks, verdict = waits(resend, checks * 0.005, acked=True, subscribers=3)
    assert verdict == 'resend' and checks == pytest.approx(1.0 / 0.005, abs=1)
    # And again a timeout later.
    assert waits(resend, 2.0, acked=True, subscribers=3)[1] == 'resend'
    # A new step starts over.
    resend.published(3.0, 3)
    assert waits(resend, 3.0, acked=True, subscribers=3)[1] == 'answering'


def test_a_node_continued_just_before_the_verdict_is_given_time_to_answer():
    """SIGCONT right before the wait ends: acknowledged at once, answered later: no resend."""
    resend = Resend(timeout=1.0)
    resend.published(0.0, 3)
    assert waits(resend, 0.0, acked=False, subscribers=3)[1] == 'waiting'
    assert waits(resend, 1.0, acked=True, subscribers=3)[1] == 'answering'
    # It answered: the next step is published and waited for from the start.
    resend.published(2.5, 3)
    assert waits(resend, 2.5, acked=False, subscribers=3)[1] == 'waiting'


def test_a_stopped_subscriber_is_waited_for_not_sent_the_step_again():
    """A subscriber that has not acknowledged (SIGSTOP) will still get the step: report."""
    resend = Resend(timeout=1.0)
    resend.published(0.0, 3)
    assert waits(resend, 0.0, acked=False, subscribers=3)[1] == 'waiting'
    assert waits(resend, 1.0, acked=False, subscribers=3)[1] == 'waiting'


def test_a_subscriber_that_joined_since_gets_the_step_again():
    """A restarted node never saw the step (volatile): re-publish at once after the wait."""
    resend = Resend(timeout=1.0)
    resend.published(0.0, 3)
    assert waits(resend, 0.0, acked=False, subscribers=4)[1] == 'resend'


def test_a_stall_of_the_plant_itself_does_not_count():
    """The plant was stopped for 60 s: after SIGCONT it does not publish the step again."""
    resend = Resend(timeout=1.0)
    resend.published(0.0, 3)
    assert resend.check(60.0, lambda: True, 3) is None  # one credit counted
    checks, _ = waits(resend, 60.0, acked=True, subscribers=3)
    assert checks == pytest.approx((1.0 - RESEND_CREDIT) / 0.005, abs=1)
    resend.stop()
    assert resend.check(1000.0, lambda: True, 3) is None


def test_real_time_cycles():
    cycles = Cycles(0.005)
    assert cycles.tick(0.0, 0, command_step=0) == (None, False, False, False)
    error, late, missed, on_time = cycles.tick(0.005, 1, command_step=1)
    assert error == pytest.approx(0.0) and not (late or missed or on_time)
    # A missed command while the plant kept time: the loop was late.
    assert cycles.tick(0.010, 2, command_step=1)[1:] == (False, True, True)
    # A late tick (a stalled machine): the miss is not the loop's, nor on the next tick.
    error, late, missed, on_time = cycles.tick(0.015 + 2 * LATE_CYCLE, 3, command_step=2)
    assert late and missed and not on_time
    assert cycles.tick(0.020 + 2 * LATE_CYCLE, 4, command_step=3)[1:] == (False, True, False)


def test_lockstep_runs_at_most_the_lead_ahead_of_the_recorder():
    """A stopped recorder holds the run within the publishers' replay: the bag loses nothing."""
    pace = RecorderPace(RECORDER_LEAD)
    assert RECORDER_LEAD < REPLAY_DEPTH
    assert pace.may_publish(RECORDER_LEAD - 1, recording=True)  # nothing written yet: -1
    assert not pace.may_publish(RECORDER_LEAD, recording=True)
    pace.progress(30)
    pace.progress(20)  # progress never goes back
    assert pace.written == 30
    assert pace.may_publish(30 + RECORDER_LEAD, True)
    assert not pace.may_publish(31 + RECORDER_LEAD, True)
    assert pace.may_publish(1000, recording=False)  # no recorder (gone): nothing to wait for
    assert RecorderPace(0).may_publish(1000, recording=True)  # not asked to wait
    pace.reset()
    assert pace.written == -1
