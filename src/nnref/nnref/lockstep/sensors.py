"""The sensor sequence rule: which /joint_states steps are the plant's, and what may follow.

Every graph node reads the plant's /joint_states as its step clock. A foreign sample (another
participant, a stale replay, a second plant) must never move that clock, so each node keeps
the sequence it accepted (``SensorSequence``) and judges every new step against it alone:

- the first step heard opens the sequence; the same step again (a re-published step) and the
  next one continue it;
- going back is a restarted plant only at step 0 after ``RESTART_SILENCE`` s without an
  accepted sample (a plant always starts there, and a process restart takes longer); any other
  step back is 'backward';
- a step farther ahead is the plant's (steps lost in an outage, a plant with another period;
  reported as a gap) while /joint_states has one publisher; with more than one it is 'future'
  until ``CONFIRM_STEPS`` consecutive steps of that new sequence arrived, so a single foreign
  stamp ahead never moves it. (A lockstep plant with another period waits for the command of
  each step: with a confirmation rule alone it would never advance.)

The other inputs of a step (the wrench, the task's target and point, a reference) are the
plant's sample of that step or answers to it, so none can be more than ``INPUT_LEAD`` steps
ahead of the newest accepted joint state (``ahead``): one for the topics' delivery order, one
more in real time. Only a foreign one is.
"""

INPUT_LEAD = 2
"""Steps another input may be ahead of the newest accepted /joint_states step."""
CONFIRM_STEPS = 3
"""Consecutive steps that confirm a sequence farther ahead while a second publisher is on."""
RESTART_SILENCE = 0.5
"""s without an accepted /joint_states before a step 0 counts as a restarted plant."""


class SensorSequence:
    """The plant's sequence of /joint_states steps as one node accepted it.

    ``problem(k, now, publishers)`` judges a new step, ``accept(k, now)`` takes it; ``seen``
    is the newest accepted step (None before the first), ``gap`` the (previous, k) of the last
    accepted step when it came after lost steps (else None).
    """

    def __init__(self):
        """Nothing accepted yet."""
        self.seen = None
        self.gap = None
        self._accepted_at = None
        self._candidate = None  # (step, count) of a sequence far ahead, being confirmed

    def problem(self, k, now, publishers):
        """Return why /joint_states step k does not continue the sequence, or None.

        now: the time [s] (the clock of ``accept``); publishers: a callable returning the
        number of publishers on /joint_states (asked only for a step far ahead).
        """
        seen = self.seen
        if seen is None or seen <= k <= seen + 1:
            self._candidate = None
            return None
        if k < seen:
            if k == 0 and now - self._accepted_at >= RESTART_SILENCE:
                self._candidate = None
                return None
            return 'backward'
        if publishers() <= 1:
            self._candidate = None
            return None
        candidate = self._candidate
        if candidate is not None and k in (candidate[0], candidate[0] + 1):
            n = candidate[1] + (k != candidate[0])
        else:
            n = 1
        if n >= CONFIRM_STEPS:
            self._candidate = None
            return None
        self._candidate = (k, n)
        return 'future'

    def accept(self, k, now):
        """Take step k (one ``problem`` found none for) as the plant's; return ``gap``."""
        previous = self.seen
        self.gap = (previous, k) if previous is not None and k > previous + 1 else None
        self.seen = k
        self._accepted_at = now
        return self.gap

    def ahead(self, k):
        """Return True if another input stamped step k is ahead of what the plant can be at."""
        return self.seen is not None and k > self.seen + INPUT_LEAD
