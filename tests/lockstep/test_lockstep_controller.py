"""The controller's wait-and-hold rule (no rclpy): when a step is computed without its input."""

import pytest

from nnref.lockstep.controller import ReferenceWait, SENSORS, WAIT_CREDIT

CHECK = 0.002  # the controller node's check period


def due_after(wait, start, k_last=-1, holding=False, n=100000):
    """Check every CHECK s from ``start``; return (checks, step) of the first step due."""
    for i in range(1, n + 1):
        k = wait.due(start + i * CHECK, k_last, holding)
        if k is not None:
            return i, k
    return None


def test_lockstep_waits_for_all_inputs_then_holds_after_the_timeout():
    wait = ReferenceWait(True, timeout=0.5, held_timeout=0.02)
    assert wait.required is None  # the join waits for every input
    wait.sensors(5, 100.0, last=4)
    checks, k = due_after(wait, 100.0)
    assert k == 5 and checks == pytest.approx(0.5 / CHECK, abs=2)
    # Due again at every check until the step is answered (nothing valid to hold yet).
    assert wait.due(101.0, 4, False) == 5
    wait.answered()
    assert wait.due(102.0, 5, False) is None


def test_a_stall_of_the_controller_does_not_count_as_waiting():
    """A 1 s freeze counts WAIT_CREDIT; the timeout still needs its waiting in checks."""
    wait = ReferenceWait(True, timeout=0.5, held_timeout=0.02)
    wait.sensors(5, 100.0, last=4)
    assert wait.due(101.0, 4, False) is None  # the process did not run for a second
    checks, _ = due_after(wait, 101.0)
    assert checks == pytest.approx((0.5 - WAIT_CREDIT) / CHECK, abs=2)


def test_after_a_held_step_the_wait_is_the_held_timeout():
    wait = ReferenceWait(True, timeout=0.5, held_timeout=0.02)
    wait.sensors(6, 0.0, last=5)
    checks, _ = due_after(wait, 0.0, k_last=5, holding=True)
    assert checks == pytest.approx(0.02 / CHECK, abs=1)


def test_a_step_answered_meanwhile_ends_the_wait():
    wait = ReferenceWait(True, timeout=0.5, held_timeout=0.02)
    wait.sensors(5, 0.0, last=4)
    assert wait.due(10.0, 5, False) is None  # answered by all its inputs
    wait.sensors(5, 10.0, last=5)  # a re-published step 5: nothing to wait for
    assert due_after(wait, 10.0, k_last=5, n=1000) is None


def test_what_may_be_computed():
    """Lockstep: after the wait only with something valid to hold.

    A contested reference that cannot be used is waited past (up to the timeout). Real time:
    always at once.
    """
    lockstep = ReferenceWait(True, timeout=0.5, held_timeout=0.02)
    unusable, usable = (lambda: False), (lambda: True)
    assert lockstep.compute(timed_out=False, ready=False, contested=False, usable=unusable)
    assert not lockstep.compute(timed_out=True, ready=False, contested=False, usable=usable)
    assert lockstep.compute(timed_out=True, ready=True, contested=True, usable=unusable)
    assert not lockstep.compute(timed_out=False, ready=True, contested=True, usable=unusable)
    assert lockstep.compute(timed_out=False, ready=True, contested=True, usable=usable)
    realtime = ReferenceWait(False, timeout=0.5, held_timeout=0.02)
    assert realtime.required == SENSORS
    assert realtime.compute(timed_out=False, ready=False, contested=True, usable=unusable)
    realtime.sensors(5, 0.0, last=4)
    assert due_after(realtime, 0.0, n=1000) is None  # real time never waits
