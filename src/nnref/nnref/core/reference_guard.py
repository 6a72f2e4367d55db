"""Reference validation and watchdog of the sealed controller (ROS-free).

A sealed industrial controller protects itself from whatever an external system sends it
(KUKA RSI holds the last correction on a late packet, FZI cartesian_controllers drop NaN
targets). ``ReferenceGuard`` is that protection for nnref's controller, used identically by the
controller node and by the core closed loop (``nnref.core.simulation``), so a graph run with
faults still has a ROS-free twin.

Per reference, on arrival (``offer``): reject a wrong frame, non-finite values, a point outside
the workspace (the reachable annulus of the arm and a box), velocities/accelerations above their
limits, a position jump from the last valid reference larger than ``max_step`` per elapsed step,
and stamps that are stale, out of order, too far in the future or in conflict with an already
accepted reference of the same step. Every rejection is counted by reason.

Per control step (``select``): use the accepted reference of the step if there is one; otherwise
hold the last valid reference as a stationary point (its position, zero velocity and
acceleration: holding a velocity feed-forward would drift). In real time (``latest``) a
reference one or two cycles late is not a hold: for up to ``reuse_steps`` consecutive cycles
without a new reference the last valid one is used again as published, velocity and
acceleration included, as RSI keeps its last correction (a stationary point for one late
cycle is a velocity step of the whole reference speed: measured, it kicked the tool above the
1 m/s stop in the approach). After ``max_missed_steps``
consecutive steps without a valid reference the guard latches 'reference lost' and keeps
holding; it recovers after ``recovery_steps`` consecutive fresh references when ``recovery`` is
'auto', never (until restart) when it is 'latch'.
"""

from dataclasses import dataclass
import math

from nnref.core.schema import check, param
from nnref.core.signals import ReferencePoint

REJECTION_REASONS = ('frame', 'non_finite', 'workspace', 'limits', 'rate', 'offset', 'stale',
                     'out_of_order', 'future', 'conflict', 'malformed')
RECOVERY_MODES = ('auto', 'latch')
CANDIDATES_PER_STEP = 4  # references kept for one lockstep step: the first and its fallbacks
REJECTION_REASONS = ('malformed', 'frame', 'non_finite', 'workspace', 'limits', 'future',
                     'out_of_order', 'stale', 'conflict', 'rate', 'offset')
"""Why a reference is rejected: on arrival (``offer``; 'malformed' by the node that cannot
read the message) or at use (``select``: 'rate', 'offset')."""


@dataclass(frozen=True)
class ReferenceGuardConfig:
    """Limits of the reference watchdog and validation (defaults never bind a normal run).

    frame_id: the frame every reference must be given in.
    max_missed_steps: consecutive control steps without a valid reference before the
        'reference lost' fault latches.
    recovery: 'auto' (clear the fault and follow references again after ``recovery_steps``
        consecutive fresh ones) or 'latch' (hold until restart).
    max_step: largest position change [m] of a reference per elapsed control step, measured
        from the last valid reference (the allowance grows with the steps since then).
    workspace_radius: (r_min, r_max) [m] of the admissible annulus around the base (the arm
        reaches 0 .. l1 + l2 = 0.8 m; the margins keep it off its singularities).
    workspace_box: (x_min, x_max, y_min, y_max) [m] of the admissible box.
    max_velocity, max_acceleration: bounds of |v| [m/s] and |a| [m/s^2] of a reference.
    max_lead_steps: a reference stamped more than this many steps after the newest sensor data
        is rejected ('future').
    max_offset: a reference whose position is farther than this from the measured tool
        position [m] when it is used is rejected ('offset'); it keeps a far reference (a
        wound-up correction, a hostile point) from slamming the tool at the wall.
    reuse_steps: real time only: consecutive cycles without a new reference in which the last
        valid reference is used again as published (counted as ``reused``, and as misses of
        the watchdog) before the stationary hold.
    """

    frame_id: str = param('base_link', 'frame every reference must be given in')
    max_missed_steps: int = param(10, "consecutive steps without a valid reference before "
                                  "'reference lost' latches", low=1, high=100000)
    recovery: str = param('auto', "after 'reference lost': auto (follow fresh references "
                          'again) or latch (hold until restart)', choices=RECOVERY_MODES)
    recovery_steps: int = param(1, "consecutive fresh references that end 'reference lost' "
                                '(recovery auto)', low=1, high=100000)
    max_step: float = param(0.05, 'largest reference position change per elapsed control step',
                            unit='m', low=0.0, open_low=True, high=1e9)
    workspace_radius: tuple = param((0.05, 0.79), 'admissible annulus [r_min, r_max] around '
                                    'the base', unit='m', low=0.0, high=1e9)
    workspace_box: tuple = param((-0.8, 0.8, -0.8, 0.8), 'admissible box [x_min, x_max, y_min, '
                                 'y_max]', unit='m', low=-1e9, high=1e9)
    max_velocity: float = param(5.0, 'largest reference speed', unit='m/s', low=0.0,
                                open_low=True, high=1e9)
    max_acceleration: float = param(100.0, 'largest reference acceleration', unit='m/s^2',
                                    low=0.0, open_low=True, high=1e9)
    max_lead_steps: int = param(20, 'references stamped more steps ahead of the sensor data '
                                'are rejected', low=0, high=100000)
    max_offset: float = param(0.15, 'references farther than this from the measured tool '
                              'position are rejected', unit='m', low=0.0, open_low=True,
                              high=1e9)
    reuse_steps: int = param(2, 'real time: consecutive cycles without a new reference that '
                             'use the last valid one as published before it is held as a '
                             'stationary point', low=0, high=100)

    def __post_init__(self):
        """Validate the limits."""
        check(self)
        if not self.frame_id:
            raise ValueError('ReferenceGuardConfig.frame_id must not be empty')
        r_min, r_max = self.workspace_radius
        if not r_min < r_max:
            raise ValueError(f'workspace_radius needs r_min < r_max: {self.workspace_radius}')
        x0, x1, y0, y1 = self.workspace_box
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f'workspace_box needs x_min < x_max, y_min < y_max: '
                             f'{self.workspace_box}')


def _finite(point):
    return all(math.isfinite(v) for v in (point.x, point.y, point.vx, point.vy, point.ax,
                                          point.ay))


class ReferenceGuard:
    """Validates references on arrival and chooses the reference of every control step.

    Lockstep: ``offer(k, ...)`` stores an accepted reference for step k; ``select(k)`` takes
    it (or holds). Realtime (``latest=True``): ``select`` takes the newest accepted reference
    that arrived since the previous step.
    """

    def __init__(self, config=ReferenceGuardConfig(), latest=False):
        """Start without any valid reference."""
        self.config = config
        self.latest = latest
        self.rejections = {}  # reason -> count, of the reasons that happened
        self.held = 0
        self.reused = 0
        self.lost_events = 0
        self.reset()

    def reset(self):
        """Forget every reference (a restarted plant); the counters are kept."""
        self.last_valid = None
        self.last_valid_step = None
        self.newest_step = None  # newest accepted stamp
        self.missed = 0
        self.fresh = 0
        self.lost = False
        self.lost_step = None
        self.events = []
        self._pending = {}  # step -> accepted references (lockstep: the first, then fallbacks)
        self._last_offered = None
        self._last_used = None  # the step where last_valid was used

    def has(self, k):
        """Return True if an accepted reference for step k is waiting (lockstep)."""
        return k in self._pending

    def ready(self):
        """Return True once ``select`` can give a reference: one was valid, or one is waiting."""
        return self.last_valid is not None or bool(self._pending)

    def reject(self, reason):
        """Count a rejection by reason and return the reason."""
        self.rejections[reason] = self.rejections.get(reason, 0) + 1
        return reason

    def offer(self, k, frame_id, point, k_now=None, k_done=None):
        """Validate a reference stamped step k; return None if accepted, else the reason.

        k_now: newest step of the sensor data (None: none yet); k_done: the last step already
        computed (None: none). Exact repeats of an accepted reference are ignored (None).
        """
        c = self.config
        if frame_id != c.frame_id:
            return self.reject('frame')
        if not _finite(point):
            return self.reject('non_finite')
        r_min, r_max = c.workspace_radius
        x0, x1, y0, y1 = c.workspace_box
        if not (r_min <= math.hypot(point.x, point.y) <= r_max and x0 <= point.x <= x1
                and y0 <= point.y <= y1):
            return self.reject('workspace')
        if (math.hypot(point.vx, point.vy) > c.max_velocity
                or math.hypot(point.ax, point.ay) > c.max_acceleration):
            return self.reject('limits')
        if k_now is not None and k > k_now + c.max_lead_steps:
            return self.reject('future')
        if self.latest:
            if self.newest_step is not None and k <= self.newest_step:
                return self.reject('out_of_order')
            if k_now is not None and k < k_now - c.max_missed_steps:
                return self.reject('stale')
        else:
            candidates = self._pending.get(k)
            if candidates:
                if point in candidates:
                    return None  # an exact repeat
                if len(candidates) < CANDIDATES_PER_STEP:
                    candidates.append(point)  # a fallback only (see select)
                return self.reject('conflict')
            if k_done is not None and k <= k_done:
                if k == self.last_valid_step and point == self._last_offered:
                    return None  # an answer to a re-published step
                return self.reject('stale')
        if self.last_valid is not None:
            steps = max(1, k - self.last_valid_step)
            if math.hypot(point.x - self.last_valid.x,
                          point.y - self.last_valid.y) > c.max_step * steps:
                return self.reject('rate')
        if self.latest:
            self._pending = {k: point}
        else:
            self._pending[k] = [point]
            if len(self._pending) > 4 * (c.max_lead_steps + 1):
                del self._pending[min(self._pending)]
        if self.newest_step is None or k > self.newest_step:
            self.newest_step = k
        return None

    def usable(self, k, tool=None):
        """Return True if an accepted reference of step k passes the checks at use (lockstep)."""
        return any(self._unusable(k, point, tool) is None for point in self._pending.get(k, ()))

    def _unusable(self, k, point, tool):
        """Return why ``point`` cannot be used at step k ('rate', 'offset'), or None.

        The rate allowance is checked again here, from the step where the last valid
        reference was used to the step of use k: a reference stamped ahead had the allowance
        of its stamp's distance when it arrived, but is used after the references between.
        """
        c = self.config
        if self.last_valid is not None:
            steps = max(1, k - self._last_used)
            if math.hypot(point.x - self.last_valid.x,
                          point.y - self.last_valid.y) > c.max_step * steps:
                return 'rate'
        if tool is not None and not math.hypot(point.x - tool[0],
                                               point.y - tool[1]) <= c.max_offset:
            return 'offset'
        return None

    def select(self, k, tool=None):
        """Return the reference to use at step k (None until a first valid one arrived).

        tool: the measured tool position (x, y); a candidate farther than ``max_offset`` from
        it is rejected ('offset') and counts as a miss.

        Updates the watchdog; ``events`` then lists what changed: 'lost' when the fault
        latches, 'recovered' when it clears.
        """
        self.events = []
        c = self.config
        if self.latest:
            candidates = ()
            if self._pending:
                (step, candidate), = self._pending.items()
                candidates = (candidate,)
                self._pending = {}
        else:
            step = k
            candidates = self._pending.pop(k, ())
            for old in [key for key in self._pending if key < k]:
                del self._pending[old]
        candidate = None
        for point in candidates:
            reason = self._unusable(k, point, tool)
            if reason is None:
                candidate = point
                break
            self.reject(reason)
        if candidate is not None:
            self.missed = 0
            if self.lost:
                self.fresh += 1
                if c.recovery == 'auto' and self.fresh >= c.recovery_steps:
                    self.lost = False
                    self.events.append('recovered')
            if not self.lost:
                self.last_valid, self.last_valid_step = candidate, step
                self._last_used = k
                self._last_offered = candidate
                return candidate
        else:
            self.fresh = 0
            self.missed += 1
            if not self.lost and self.missed >= c.max_missed_steps:
                self.lost, self.lost_step = True, k
                self.lost_events += 1
                self.events.append('lost')
        if self.last_valid is None:
            return None
        if self.latest and not self.lost and 1 <= self.missed <= c.reuse_steps:
            self.reused += 1
            return self.last_valid  # a late cycle: the last reference as it was published
        self.held += 1
        return ReferencePoint(x=self.last_valid.x, y=self.last_valid.y)
