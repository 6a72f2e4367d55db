"""Waiting, counted on the waiter's own checks: a stall of its process is no waiting.

A lockstep run stands still in sim time while a node waits, so what decides that a wait is over
(hold the last reference, re-publish a step, report a silent input) must count the time the
node spent waiting, not wall time: a process stopped by SIGSTOP, a swapped-out virtual machine
or a debugger stands still too, and must not change the run when it goes on. ``Wait`` counts
each check's time since the previous one, but at most ``credit`` seconds: a check that comes
late (the waiter itself did not run) counts one ``credit``. ``now`` is any monotonic clock [s].
"""


class Wait:
    """Waits for one thing (``what``: a step, say) and tells when the wait has lasted long."""

    def __init__(self, credit):
        """Count at most ``credit`` seconds per check (a few check periods)."""
        if not credit > 0.0:
            raise ValueError(f'credit must be > 0 s, not {credit}')
        self.credit = credit
        self.what = None  # what is waited for; None: not waiting
        self.waited = 0.0
        self._checked = 0.0

    @property
    def waiting(self):
        """Return True while waiting for something."""
        return self.what is not None

    def start(self, now, what=True):
        """Start waiting for ``what`` at ``now`` (again from 0 s)."""
        self.what = what
        self.waited = 0.0
        self._checked = now

    def stop(self):
        """Stop waiting."""
        self.what = None

    def check(self, now, limit):
        """Count the time since the last check; return True once the waiting exceeds ``limit``.

        Not waiting: False.
        """
        if self.what is None:
            return False
        self.waited += min(max(0.0, now - self._checked), self.credit)
        self._checked = now
        return self.waited > limit


class Silence:
    """Reports an input that stayed silent for ``timeout`` seconds of waiting (a watchdog).

    ``heard(now)`` at every accepted sample; ``check(now)`` on a timer returns True once per
    silence, when it has lasted ``timeout``. Before the first sample nothing is reported.
    """

    def __init__(self, timeout, credit):
        """Report after ``timeout`` s; ``credit``: see ``Wait`` (about two timer periods)."""
        self.timeout = timeout
        self._wait = Wait(credit)

    def heard(self, now):
        """Note an accepted sample at ``now``."""
        self._wait.start(now)

    def check(self, now):
        """Return True when the silence has just lasted ``timeout`` (then not again)."""
        if self._wait.check(now, self.timeout):
            self._wait.stop()
            return True
        return False
