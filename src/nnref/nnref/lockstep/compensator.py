"""The compensator's step rule: skip the steps that come too late, and resync after an outage.

The compensator never answers a step that comes too late (``LateSteps.skip``): in lockstep one
the plant has passed (it publishes step k + 1 only once the command of step k was computed, so
a later reference is never used), in real time one more than ``STALE_STEPS`` behind (the
controller takes the latest reference, but not one that old). The plant's newest step is that
of its sim clock (``PlantClock``, validated) or of the newest joint state; one joint state ahead
may be a foreign sample (the first valid sample of a step wins), so two are needed.

After an outage the publishers replay up to ``REPLAY_DEPTH`` old steps, and a lockstep plant
runs on while the controller holds. Inputs coming back after an outage, and in lockstep every
late step, pause learning until ``RESYNC_STEPS`` steps were answered in time: eq. (25) would
judge outputs the controller never used (measured across two hosts: learning from the replayed
data of a hold drove the corrections to the envelope and the force swung between 0 and 69 N).
An outage is steps missing (a gap in the plant's sequence) on the step clock, the same in both
timings; in real time also a silence of the inputs on the wall clock (the plant kept running,
its steps went elsewhere). In lockstep a silence is no outage: sim time stood still with it
(a node stopped for a while), and the run must not change because of it.
"""

from nnref.lockstep.topics import REPLAY_DEPTH

STALE_STEPS = 10
"""Real time: a step more than this many steps behind the plant is not answered."""
RESYNC_STEPS = 10
"""Steps answered in time before learning resumes after an outage or a late step."""
CLOCK_LEAD = 2 * REPLAY_DEPTH
"""Steps the sim clock may be ahead of the newest joint state (a replay after an outage)."""


class PlantClock:
    """The plant's current step by its sim clock (/clock), as far as it is plausible."""

    def __init__(self):
        """No clock yet (step -1)."""
        self.step = -1

    def offer(self, sec, nanosec, index, newest):
        """Take a /clock time; return None, or why it is rejected ('invalid', 'future').

        index: a callable returning the step of the time (asked only for a valid one); newest:
        the newest joint-state step (None: none yet). 'invalid': before 0 or off the
        nanosecond range; 'future': more than ``CLOCK_LEAD`` steps ahead of ``newest`` (after
        an outage the plant is at most the replay depth ahead of the replayed steps: a far
        clock is not the plant's).
        """
        if sec < 0 or not 0 <= nanosec < 1_000_000_000:
            return 'invalid'
        k = index()
        if k > (newest or 0) + CLOCK_LEAD:
            return 'future'
        self.step = k
        return None

    def reset(self):
        """Forget the clock (a restarted plant)."""
        self.step = -1


class LateSteps:
    """Which steps come too late to answer, and when learning pauses.

    lockstep: the timing (see the module docstring): the lag a step may have (0, or
    ``STALE_STEPS`` in real time), whether a late step pauses learning (lockstep) and whether
    an input silence on the wall clock is an outage (real time).
    """

    def __init__(self, lockstep):
        """Judge steps by the rules of lockstep (True) or real time."""
        self.lockstep = lockstep
        self.lag = 0 if lockstep else STALE_STEPS
        self.skipped = -1  # the newest step skipped as too late

    def skip(self, k, newest, clock):
        """Return None when step k is to be answered, else why not: 'late' or 'skipped'.

        newest: the newest joint-state step; clock: the plant's step by its sim clock (-1:
        none). 'late': k comes too late, the first time (``skipped`` is then k; count it, and
        pause learning if ``late_pauses_learning``); 'skipped': a step skipped already.
        """
        if k <= self.skipped:
            return 'skipped'
        plant = max(newest - 1, clock)
        if k >= plant - self.lag:
            return None
        self.skipped = k
        return 'late'

    @property
    def late_pauses_learning(self):
        """Return True when a late step pauses learning (lockstep)."""
        return self.lockstep

    def outage(self, k, last, gap, silent):
        """Return True when step k is the first after an outage: learning pauses.

        last: the last step answered (-1: none); gap: steps are missing before k; silent: the
        inputs were silent on the wall clock before k (the sensor watchdog).
        """
        return (gap or (silent and not self.lockstep)) and k > last >= 0

    def reset(self):
        """Start a new run (a restarted plant): none of its steps was skipped."""
        self.skipped = -1
