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

from nnref.core.kernel import kernel
from nnref.core.schema import check, param
from nnref.core.signals import reference_tuple, ReferencePoint

RECOVERY_MODES = ('auto', 'latch')
CANDIDATES_PER_STEP = 4  # references kept for one lockstep step: the first and its fallbacks
REJECTION_REASONS = ('malformed', 'frame', 'non_finite', 'workspace', 'limits', 'future',
                     'out_of_order', 'stale', 'conflict', 'rate', 'offset')
"""Why a reference is rejected: on arrival (``offer``; 'malformed' by the node that cannot
read the message) or at use (``select``: 'rate', 'offset')."""
ACCEPTED = -1
"""What the check kernels return for a reference they accept (else an index of the above)."""
(NON_FINITE, WORKSPACE, LIMITS, FUTURE, OUT_OF_ORDER, STALE, RATE,
 OFFSET) = (REJECTION_REASONS.index(name) for name in (
     'non_finite', 'workspace', 'limits', 'future', 'out_of_order', 'stale', 'rate', 'offset'))
USE, NOTHING, REUSE, HOLD = range(4)
"""What ``watchdog`` decides for a step: use the candidate, no reference yet, the last valid
one as published (real time), or the last valid one as a stationary point."""
NO_EVENT, LOST, RECOVERED = range(3)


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


class ReferenceGuard:
    """Validates references on arrival and chooses the reference of every control step.

    Lockstep: ``offer(k, ...)`` stores an accepted reference for step k; ``select(k)`` takes
    it (or holds). Realtime (``latest=True``): ``select`` takes the newest accepted reference
    that arrived since the previous step.
    """

    def __init__(self, config=ReferenceGuardConfig(), latest=False):
        """Start without any valid reference."""
        self.config = config
        self.params = guard_params(config)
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
        p = reference_tuple(point)
        now = k_now is not None
        code = arrival_reason(self.params, p, k, now, k_now if now else 0)
        if code == ACCEPTED and self.latest:
            newest = self.newest_step is not None
            code = order_reason(self.params, k, now, k_now if now else 0, newest,
                                self.newest_step if newest else 0)
        if code != ACCEPTED:
            return self.reject(REJECTION_REASONS[code])
        if not self.latest:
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
        last = self.last_valid
        if last is not None and rate_exceeded(self.params, p[0], p[1], k, last.x, last.y,
                                              self.last_valid_step):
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
        return any(self._unusable(k, point, tool) == ACCEPTED
                   for point in self._pending.get(k, ()))

    def _unusable(self, k, point, tool):
        """Return why ``point`` cannot be used at step k (RATE, OFFSET), or ACCEPTED."""
        last = self.last_valid
        has_last, has_tool = last is not None, tool is not None
        return use_reason(self.params, point.x, point.y, k, has_last,
                          last.x if has_last else 0.0, last.y if has_last else 0.0,
                          self._last_used if has_last else 0, has_tool,
                          tool[0] if has_tool else 0.0, tool[1] if has_tool else 0.0)

    def select(self, k, tool=None):
        """Return the reference to use at step k (None until a first valid one arrived).

        tool: the measured tool position (x, y); a candidate farther than ``max_offset`` from
        it is rejected ('offset') and counts as a miss.

        Updates the watchdog (``watchdog``); ``events`` then lists what changed: 'lost' when
        the fault latches, 'recovered' when it clears.
        """
        self.events = []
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
            if reason == ACCEPTED:
                candidate = point
                break
            self.reject(REJECTION_REASONS[reason])
        self.missed, self.fresh, self.lost, action, event = watchdog(
            self.params, self.latest, candidate is not None, self.missed, self.fresh, self.lost,
            self.last_valid is not None)
        if event == LOST:
            self.lost_step = k
            self.lost_events += 1
            self.events.append('lost')
        elif event == RECOVERED:
            self.events.append('recovered')
        if action == USE:
            self.last_valid, self.last_valid_step = candidate, step
            self._last_used = k
            self._last_offered = candidate
            return candidate
        if action == NOTHING:
            return None
        if action == REUSE:
            self.reused += 1
            return self.last_valid  # a late cycle: the last reference as it was published
        self.held += 1
        return ReferencePoint(x=self.last_valid.x, y=self.last_valid.y)


def guard_params(c):
    """Return the guard's kernel constants (a tuple of floats) of a ``ReferenceGuardConfig``."""
    return (*(float(v) for v in c.workspace_radius + c.workspace_box),
            float(c.max_velocity), float(c.max_acceleration), float(c.max_lead_steps),
            float(c.max_missed_steps), float(c.max_step), float(c.max_offset),
            1.0 if c.recovery == 'auto' else 0.0, float(c.recovery_steps),
            float(c.reuse_steps))


@kernel
def arrival_reason(p, point, k, has_now, k_now):
    """Return NON_FINITE, WORKSPACE, LIMITS, FUTURE or ACCEPTED for a reference stamped k.

    point: (x, y, vx, vy, ax, ay); k_now: the newest step of the sensor data (if has_now).
    """
    x, y, vx, vy, ax, ay = point
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(vx) and math.isfinite(vy)
            and math.isfinite(ax) and math.isfinite(ay)):
        return NON_FINITE
    if not (p[0] <= math.hypot(x, y) <= p[1] and p[2] <= x <= p[3] and p[4] <= y <= p[5]):
        return WORKSPACE
    if math.hypot(vx, vy) > p[6] or math.hypot(ax, ay) > p[7]:
        return LIMITS
    if has_now and k > k_now + p[8]:
        return FUTURE
    return ACCEPTED


@kernel
def order_reason(p, k, has_now, k_now, has_newest, newest):
    """Return OUT_OF_ORDER, STALE or ACCEPTED for a reference stamped k (real time)."""
    if has_newest and k <= newest:
        return OUT_OF_ORDER
    if has_now and k < k_now - p[9]:
        return STALE
    return ACCEPTED


@kernel
def rate_exceeded(p, x, y, k, last_x, last_y, since):
    """Return True if (x, y) at step k is farther from the last valid one than max_step allows.

    since: the step the allowance counts from (the allowance grows with the steps since).
    """
    steps = max(1, k - since)
    return math.hypot(x - last_x, y - last_y) > p[10] * steps


@kernel
def use_reason(p, x, y, k, has_last, last_x, last_y, last_used, has_tool, tool_x, tool_y):
    """Return RATE, OFFSET or ACCEPTED for a candidate at (x, y) used at step k.

    The rate allowance is checked again here, from the step where the last valid reference
    was used to the step of use k: a reference stamped ahead had the allowance of its stamp's
    distance when it arrived, but is used after the references between.
    """
    if has_last and rate_exceeded(p, x, y, k, last_x, last_y, last_used):
        return RATE
    if has_tool and not math.hypot(x - tool_x, y - tool_y) <= p[11]:
        return OFFSET
    return ACCEPTED


@kernel
def watchdog(p, latest, found, missed, fresh, lost, has_last):
    """Return (missed, fresh, lost, action, event) of one control step's watchdog.

    found: a usable candidate arrived for this step; has_last: a valid reference was ever used.
    action: USE, NOTHING, REUSE or HOLD; event: NO_EVENT, LOST or RECOVERED.
    """
    event = NO_EVENT
    if found:
        missed = 0
        if lost:
            fresh += 1
            if p[12] != 0.0 and fresh >= p[13]:
                lost = False
                event = RECOVERED
        if not lost:
            return missed, fresh, lost, USE, event
    else:
        fresh = 0
        missed += 1
        if not lost and missed >= p[9]:
            lost = True
            event = LOST
    if not has_last:
        return missed, fresh, lost, NOTHING, event
    if latest and not lost and 1 <= missed <= p[14]:
        return missed, fresh, lost, REUSE, event
    return missed, fresh, lost, HOLD, event
