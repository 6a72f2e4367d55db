"""How far the bag is, as the recorder reports it to the plant (``nnref.bag.progress``)."""

import pytest

from nnref.bag.progress import BagProgress, CHECK_PERIOD
from nnref.lockstep.topics import JOINT_STATES, TARGET_WRENCH, WRENCH

MS = 1_000_000  # ns


def write_step(progress, k, topics=(JOINT_STATES, WRENCH, TARGET_WRENCH)):
    for topic in topics:
        progress.written(topic, 5 * k * MS)


def checks(progress, start, seconds, period=CHECK_PERIOD):
    """Report every ``period`` from ``start`` for ``seconds``; return the last report."""
    n = int(round(seconds / period))
    report = None
    for i in range(1, n + 1):
        report = progress.report(start + i * period)
    return report


def test_the_report_is_the_oldest_newest_step_of_every_tracked_topic():
    progress = BagProgress((WRENCH, TARGET_WRENCH))
    assert progress.report(0.0) is None  # nothing written
    write_step(progress, 0)
    assert progress.report(0.0) == 0
    progress.written(JOINT_STATES, 5 * MS)  # step 1's joint state came first, as it does
    assert progress.report(0.01) == 0
    write_step(progress, 1, (WRENCH, TARGET_WRENCH))
    assert progress.report(0.02) == 5 * MS


def test_joint_states_alone_is_not_how_far_the_bag_is():
    """A recorder continued after a stop: the plant's samples back at once, the task's later."""
    progress = BagProgress((WRENCH, TARGET_WRENCH))
    for k in range(207):
        write_step(progress, k)
    for k in range(207, 251):
        write_step(progress, k, (JOINT_STATES, WRENCH))
    assert progress.report(1.0) == 206 * 5 * MS  # the plant may not go past 206 + lead
    assert progress.behind() == [TARGET_WRENCH]
    assert checks(progress, 1.0, 2.0) == 206 * 5 * MS  # a repair takes its time: still held
    write_step(progress, 207, (TARGET_WRENCH,))  # the repair comes, in order
    assert progress.report(3.1) == 207 * 5 * MS
    for k in range(208, 251):
        write_step(progress, k, (TARGET_WRENCH,))
    assert progress.report(3.2) == 250 * 5 * MS and progress.behind() == []


def test_a_topic_whose_publisher_is_gone_stops_holding_the_plant_back():
    progress = BagProgress((WRENCH, TARGET_WRENCH), give_up=5.0)
    for k in range(200):
        write_step(progress, k)
    for k in range(200, 250):
        write_step(progress, k, (JOINT_STATES, WRENCH))  # the task was killed at 199
    assert checks(progress, 0.0, 4.9) == 199 * 5 * MS
    assert progress.given_up == set()
    assert checks(progress, 4.9, 0.2) == 249 * 5 * MS
    assert progress.given_up == {TARGET_WRENCH} and progress.behind() == []
    write_step(progress, 260)  # a restarted task: it counts again from its next message
    assert progress.given_up == set()
    assert progress.report(6.0) == 260 * 5 * MS


def test_a_stall_of_the_recorder_is_no_waiting():
    """Checks that came late (the recorder itself stopped) count one credit each."""
    progress = BagProgress((TARGET_WRENCH,), give_up=5.0, credit=0.2)
    write_step(progress, 0, (JOINT_STATES, TARGET_WRENCH))
    for k in range(1, 10):
        progress.written(JOINT_STATES, 5 * k * MS)
    progress.report(0.0)
    for second in range(1, 20):  # one check a second: 19 s apart, 19 credits of 0.2 s
        assert progress.report(float(second)) == 0
    assert progress.given_up == set()


def test_a_loop_that_stands_still_gives_nothing_up():
    """A node stopped or waiting: the rest of the step is one joint state behind, for long."""
    progress = BagProgress((WRENCH, TARGET_WRENCH), give_up=5.0)
    for k in range(200):
        write_step(progress, k)
    write_step(progress, 200, (JOINT_STATES, WRENCH))
    assert checks(progress, 0.0, 60.0) == 199 * 5 * MS
    assert progress.given_up == set() and progress.behind() == []


def test_a_topic_never_written_holds_the_report_back_until_it_is_given_up():
    progress = BagProgress((TARGET_WRENCH,), give_up=1.0)
    for k in range(10):  # the plant may run its lead ahead of a report of nothing
        write_step(progress, k, (JOINT_STATES,))
    assert progress.report(0.0) is None
    assert checks(progress, 0.0, 1.1) == 9 * 5 * MS
    assert progress.given_up == {TARGET_WRENCH}


def test_other_topics_and_old_stamps_change_nothing():
    progress = BagProgress((WRENCH,))
    write_step(progress, 3, (JOINT_STATES, WRENCH))
    progress.written('/diagnostics', 10 * 5 * MS)
    progress.written(WRENCH, 5 * MS)  # an older stamp (a foreign sample, say)
    assert progress.newest[WRENCH] == 15 * MS and progress.report(0.0) == 15 * MS


def test_give_up_must_be_positive():
    with pytest.raises(ValueError, match='give_up'):
        BagProgress((WRENCH,), give_up=0.0)
