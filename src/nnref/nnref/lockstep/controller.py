"""The controller's step rule: compute a step once its inputs are in, or hold after waiting.

Lockstep: step k is computed once the joint state, the wrench, the reference and the target
stamped t_k are in (``required`` None: all of them). When the reference or the target of step k
is still missing after ``timeout`` seconds of waiting, the step is computed with the sensor data
alone and the supervisor (``nnref.core.supervisor``) holds the last valid ones; while the
previous step was held already the wait is ``held_timeout`` (short: the run goes on; long
enough for a restarted compensator to answer). The waiting is counted by ``Wait``: a stalled
process or machine does not wait (sim time stood still too), so freezing any node of a lockstep
run for less than ``timeout`` changes nothing. Real time: a step is computed as soon as its
sensor data is in (``required`` the sensors), with the latest reference and target; the
supervisor uses a late reference again and then holds, counted in cycles.
"""

from nnref.lockstep.topics import JOINT_STATES, WRENCH
from nnref.lockstep.waiting import Wait

WAIT_CREDIT = 0.02
"""s of waiting one check may count (the checks run every 2 ms)."""
SENSORS = (JOINT_STATES, WRENCH)
"""The inputs a step cannot be computed without."""


class ReferenceWait:
    """When the controller computes a step: with all its inputs, or without its reference.

    ``sensors(k, now, last)`` when the sensor data of step k is in; ``due(now, last,
    holding)`` on a timer returns the step whose wait is over (to compute with ``SENSORS``
    only), or None; ``compute(...)`` tells whether a step may be computed now.
    """

    def __init__(self, lockstep, timeout, held_timeout, credit=WAIT_CREDIT):
        """Wait ``timeout`` s (``held_timeout`` after a held one) in lockstep; not in real time."""
        self.lockstep = lockstep
        self.timeout = timeout
        self.held_timeout = held_timeout
        self.required = None if lockstep else SENSORS
        """The inputs the step join waits for before it asks ``compute``."""
        self._wait = Wait(credit)

    def sensors(self, k, now, last):
        """Start waiting for the rest of step k (lockstep) unless it is answered (k <= last)."""
        if self.lockstep and not self._wait.waiting and k > last:
            self._wait.start(now, k)

    def due(self, now, last, holding):
        """Return the step whose wait for its reference is over, or None.

        last: the last step answered; holding: the previous step was held (use
        ``held_timeout``). Returned again at every check until that step is answered.
        """
        k = self._wait.what
        if k is None:
            return None
        if k <= last:
            self._wait.stop()
            return None
        return k if self._wait.check(now, self.held_timeout if holding else self.timeout) \
            else None

    def answered(self):
        """Stop waiting: the step waited for was answered."""
        self._wait.stop()

    def compute(self, timed_out, ready, contested, usable):
        """Return True if the step may be computed now.

        timed_out: this is the computation after the wait (``due``); ready: a valid reference
        and target exist to hold (``ControllerSupervisor.ready``); contested: the reference
        topic has more than one publisher; usable: a callable, True when the reference of the
        step taken so far can be used (``ControllerSupervisor.reference_usable``).
        Lockstep only: after the wait, nothing valid to hold yet means waiting on; with a
        second publisher on the reference topic an unusable reference (a foreign one, stamped
        ahead) is waited past, up to the timeout, instead of held.
        """
        if not self.lockstep:
            return True
        if timed_out:
            return ready
        return not contested or usable()
