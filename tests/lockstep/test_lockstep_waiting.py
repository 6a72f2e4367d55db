"""Waiting counted on the waiter's checks (no rclpy): a stall is no waiting."""

import pytest

from nnref.lockstep.waiting import Silence, Wait


def checks(wait, start, period, n, limit):
    """Check ``n`` times every ``period`` s from ``start``; return the first one that was over."""
    for i in range(1, n + 1):
        if wait.check(start + i * period, limit):
            return i
    return None


def test_a_wait_is_over_after_its_limit_in_regular_checks():
    wait = Wait(credit=0.02)
    assert not wait.waiting and not wait.check(5.0, 0.0)
    wait.start(0.0, 'step 3')
    assert wait.waiting and wait.what == 'step 3'
    assert checks(wait, 0.0, 0.002, 1000, 0.5) == 251  # 0.5 s of waiting, then just over


def test_a_late_check_counts_one_credit_only():
    """The waiter stood still for 60 s (SIGSTOP, a swapped-out machine): not waiting."""
    wait = Wait(credit=0.02)
    wait.start(100.0)
    assert not wait.check(160.0, 0.5)
    assert wait.waited == pytest.approx(0.02)
    assert checks(wait, 160.0, 0.002, 1000, 0.5) == 241  # the rest of the 0.5 s


def test_a_clock_going_back_counts_nothing_and_stop_ends_the_wait():
    wait = Wait(credit=1.0)
    wait.start(10.0)
    assert not wait.check(9.0, 0.0) and wait.waited == 0.0
    wait.stop()
    assert not wait.waiting and not wait.check(100.0, 0.0)
    with pytest.raises(ValueError, match='credit'):
        Wait(credit=0.0)


def test_silence_reports_once_per_silence_and_never_before_the_first_sample():
    silence = Silence(2.0, credit=0.2)
    assert not any(silence.check(0.1 * i) for i in range(1, 100))
    silence.heard(10.0)
    reported = [i for i in range(1, 60) if silence.check(10.0 + 0.1 * i)]
    assert reported == [21]  # 2.1 s: the first check after 2 s
    silence.heard(20.0)
    assert not silence.check(20.1)  # heard again: a new silence


def test_silence_does_not_report_a_stall_of_the_watching_process():
    silence = Silence(2.0, credit=0.2)
    silence.heard(0.0)
    assert not silence.check(10.0)  # its own timer came 10 s late: 0.2 s counted
