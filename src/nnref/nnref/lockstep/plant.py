"""The plant's step rule: when it takes its first step, re-publishes one, and keeps its cycles.

``Start``: the plant takes step 0 once every node it needs (by name) has a matched
/joint_states subscription and someone publishes commands, then waits ``delay`` more (the other
endpoints of separate processes match meanwhile). A count would not do: a foreign passive
subscriber could stand in for the recorder, and the run would go unrecorded.

``Resend``: a step without a command for ``timeout`` s of waiting is published again (same
stamp; the other nodes answer it again, identically) when that can help: every subscriber has
acknowledged it for a whole further ``timeout`` and still no command came (the answer was
lost: a queue overflowed, a restarted controller missed the task's answer) or a subscriber
joined since it was published (a restarted node never saw it). A subscriber that has not
acknowledged the step yet (a stopped process; a dead one until DDS drops it when its lease
ends) gets it when it goes on: publishing it again would only repeat the step in every
recording, so the plant reports and waits. Acknowledged is not answered: a node continued
after SIGSTOP acknowledges at once and answers when its Python has caught up (measured: 1.5 s
on the loaded machine); a resend then repeated step 204 in every topic of the bag. In real
time the same rule repeats the handshake step 0 until the loop has answered it.

``RecorderPace``: in lockstep the recorder is part of the loop: the plant does not publish a
step more than ``lead`` steps ahead of the newest step the recorder reports written on every
step topic (/recorder/progress, every ``PROGRESS_EVERY`` /joint_states written and when a
lagging topic catches up: ``nnref.bag.progress``), so the publishers' histories
(``REPLAY_DEPTH``) still hold all the recorder has not received when it was stopped or lagged:
the bag loses nothing. A recorder that is gone (no progress publisher) is not waited for.

``Cycles``: the real-time plant's wall-clock ticks: period errors, late cycles, missed commands,
and whether a miss happened while the plant itself kept time.
"""

from collections import Counter

from nnref.lockstep.topics import REPLAY_DEPTH
from nnref.lockstep.waiting import Wait

PROGRESS_EVERY = 10
"""The recorder reports its progress every this many /joint_states written."""
RECORDER_LEAD = REPLAY_DEPTH // 2
"""Steps a lockstep plant may run ahead of the recorder's progress (well within the replay)."""
RESEND_CREDIT = 0.05
"""s of waiting one resend check may count (the checks run every 5 ms)."""
LATE_CYCLE = 1e-3
"""A real-time tick more than this off its period [s] is late."""
READY_MARK = 'ready:'
"""Starts the plant's log line when ``Start``'s condition first holds (its delay begins): the
scripts move a real-time graph to SCHED_FIFO then, before step 0 (scripts/lib/graph.sh)."""
HANDSHAKE_MARK = 'handshake:'
"""Starts the real-time plant's log line when it publishes the handshake step 0."""


class Start:
    """Whether the plant may take its first step (see the module docstring)."""

    def __init__(self, subscribers, delay):
        """Wait for the /joint_states subscribers named ``subscribers``, then ``delay`` s.

        ``since``: the time the start condition has held since (None: it does not hold).
        """
        self.subscribers = tuple(subscribers)
        self.delay = delay
        self.since = None

    def missing(self, names):
        """Return the needed subscribers not among ``names`` (a name given twice needs two)."""
        have = Counter(names)
        missing = []
        for name in self.subscribers:
            if have[name] > 0:
                have[name] -= 1
            else:
                missing.append(name)
        return missing

    def ready(self, now, names, matched, commanders):
        """Return True once the plant may start.

        names: node names of the /joint_states subscriptions in the ROS graph (compatible
        with the plant's publisher); matched: subscriptions the publisher has matched (all
        of them must be: the graph names one before DDS matched it); commanders: publishers
        of commands.
        """
        if self.missing(names) or matched < len(names) or commanders < 1:
            self.since = None
            return False
        if self.since is None:
            self.since = now
        return now - self.since >= self.delay


class Resend:
    """When the plant publishes its current step again (see the module docstring)."""

    def __init__(self, timeout, credit=RESEND_CREDIT):
        """Re-publish after ``timeout`` s of waiting for a command."""
        self.timeout = timeout
        self._wait = Wait(credit)
        self._acknowledged = False  # every subscriber had the step at the last verdict

    def published(self, now, subscribers):
        """Note that the current step went out at ``now`` to ``subscribers`` (their count)."""
        self._wait.start(now, subscribers)
        self._acknowledged = False

    def stop(self):
        """No command is awaited any more (the run ended)."""
        self._wait.stop()

    def check(self, now, acknowledged, subscribers):
        """Return None, 'waiting', 'answering' (report, do not publish) or 'resend'.

        acknowledged: a callable, True when every subscriber acknowledged the step (asked only
        once the wait is over); subscribers: how many /joint_states subscriptions are matched
        now (more than at ``published``: one joined). 'waiting': a subscriber has not taken
        the step; 'answering': every one has, for less than a whole wait; 'resend': every one
        has had it for a whole wait, or one joined. Every verdict starts the wait again.
        """
        before = self._wait.what
        if not self._wait.check(now, self.timeout):
            return None
        joined = subscribers > before
        self._wait.start(now, subscribers if joined else before)
        if joined:
            return 'resend'
        was, self._acknowledged = self._acknowledged, acknowledged()
        if not self._acknowledged:
            return 'waiting'
        return 'resend' if was else 'answering'


class RecorderPace:
    """Whether the plant may publish a step now, as far as the recorder is concerned."""

    def __init__(self, lead):
        """Run at most ``lead`` steps ahead of the recorder's progress (0: do not wait)."""
        self.lead = lead
        self.written = -1  # the newest step the recorder reported written

    def progress(self, k):
        """Note that the recorder has written the /joint_states of step k."""
        self.written = max(self.written, k)

    def may_publish(self, k, recording):
        """Return True if step k may be published; recording: a recorder reports progress."""
        return not (self.lead and recording) or k - self.written <= self.lead

    def reset(self):
        """Forget the progress (a new run of the recorder)."""
        self.written = -1


class Cycles:
    """The real-time plant's ticks: what each one was (late, missed, missed on time)."""

    def __init__(self, period):
        """Ticks every ``period`` s; nothing ticked yet."""
        self.period = period
        self.last_tick = None
        self._previous_late = False

    def tick(self, now, step, command_step):
        """Note a tick at ``now`` that integrates ``step``; return (error, late, missed, on_time).

        error: the period error [s] (None for the first tick); late: |error| >
        ``LATE_CYCLE``; missed: no command of this step arrived (``command_step`` is the step
        of the newest command); on_time: a miss in which the plant itself kept time (neither
        this tick nor the previous was late: the loop, not a stalled machine, was late).
        """
        error = None if self.last_tick is None else now - self.last_tick - self.period
        late = error is not None and abs(error) > LATE_CYCLE
        missed = error is not None and command_step != step
        on_time = missed and not (late or self._previous_late)
        self._previous_late = late
        self.last_tick = now
        return error, late, missed, on_time
