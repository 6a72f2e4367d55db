"""The sensor sequence rule: which /joint_states steps are the plant's, and what may follow.

Every graph node reads the plant's /joint_states as its step clock. A foreign sample (another
participant, a stale replay, a second plant) must never move that clock, so each node keeps
the sequence it accepted (``SensorSequence``) and judges every new step against it alone:

- the first step heard opens the sequence; the same step again (a re-published step) and the
  next one continue it;
- going back is a restarted plant only at step 0 after ``RESTART_SILENCE`` s in which no
  /joint_states sample was heard at all (a plant always starts there, a process restart takes
  longer, and the old plant's samples have stopped: a foreign flood of step 0 beside a running
  plant is never a restart, however late the node reads the plant's samples); any other step
  back is 'backward';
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

from nnref.lockstep.join import READ_BEHIND

INPUT_LEAD = 2
"""Steps another input may be ahead of the newest accepted /joint_states step."""
CONFIRM_STEPS = 3
"""Consecutive steps that confirm a sequence farther ahead while a second publisher is on."""
RESTART_SILENCE = 0.5
"""s without an accepted /joint_states before a step 0 counts as a restarted plant."""


class SensorSequence:
    """The plant's sequence of /joint_states steps as one node accepted it.

    ``heard(now)`` for every /joint_states sample as it arrives (whatever it holds), then
    ``problem(k, publishers)`` judges its step and ``accept(k)`` takes it; ``seen`` is the
    newest accepted step (None before the first), ``gap`` the (previous, k) of the last
    accepted step when it came after lost steps (else None).
    """

    def __init__(self):
        """Nothing heard or accepted yet."""
        self.seen = None
        self.gap = None
        self._heard_at = None
        self._silence = float('inf')  # s between the last sample heard and the one before
        self._candidate = None  # (step, count) of a sequence far ahead, being confirmed

    def heard(self, now):
        """Note a /joint_states sample arriving at ``now`` [s] (before it is judged)."""
        if self._heard_at is not None:
            self._silence = now - self._heard_at
        self._heard_at = now

    def _restart(self, k):
        return k == 0 and self._silence >= RESTART_SILENCE

    def problem(self, k, publishers):
        """Return why /joint_states step k does not continue the sequence, or None.

        publishers: a callable returning the number of publishers on /joint_states (asked
        only for a step far ahead).
        """
        seen = self.seen
        if seen is None or seen <= k <= seen + 1:
            self._candidate = None
            return None
        if k < seen:
            if self._restart(k):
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

    def behind(self, k):
        """Return True when step k is 'backward' whatever the sample holds (not read).

        More than ``READ_BEHIND`` steps back, and not a restart (step 0 after a silence).
        """
        seen = self.seen
        return seen is not None and k < seen - READ_BEHIND and not self._restart(k)

    def accept(self, k):
        """Take step k (one ``problem`` found none for) as the plant's; return ``gap``."""
        previous = self.seen
        self.gap = (previous, k) if previous is not None and k > previous + 1 else None
        self.seen = k
        return self.gap

    def ahead(self, k):
        """Return True if another input stamped step k is ahead of what the plant can be at."""
        return self.seen is not None and k > self.seen + INPUT_LEAD
