"""Correction envelope and divergence guard of the reference compensator (ROS-free).

The compensator's own protection, before anything reaches the sealed controller:

- ``CorrectionEnvelope`` clamps |phi| and its change per control step to configured bounds
  (per output [phi_p, phi_f]); clamping is counted. Inside the bounds phi passes unchanged,
  bit for bit.
- ``DivergenceGuard`` watches the law (``nnref.core.laws.base.Law``): a non-finite output, or
  a health measure (``Law.health``: the weight norm of a network) that is not finite or above
  ``max_health``, trips it. Tripped, learning is frozen and the compensator falls back to the
  law's last good state ('last_good'), passes the raw trajectory through ('pass_through',
  until restart) or passes it through for ``relearn_delay`` and then learns again from the
  initial state with its learning gains scaled by ``relearn_scale`` ('relearn', the default;
  after ``max_relearns`` trips it stays in pass-through). Restoring a saturated "last good"
  state would keep phi pinned. A correction that keeps hitting the envelope
  (``saturation_limit`` of the last ``saturation_window`` steps) trips the guard too: an
  unstable learning loop saturates long before its weights grow large.

The defaults never bind a normal run (the compensated 20 s run stays below a tenth of each).
"""

from dataclasses import dataclass
import math

from nnref.core.kernel import kernel
from nnref.core.schema import check, param

FALLBACKS = ('relearn', 'last_good', 'pass_through')


@dataclass(frozen=True)
class EnvelopeConfig:
    """Bounds of the correction and of the network.

    max_correction: (|phi_p| [m], |phi_f| [m in free space, m/s in contact]) bounds.
    max_rate: largest change of (phi_p, phi_f) per control step.
    max_health: the law's health measure (``Law.health``) above which it has diverged.
    fallback: what a tripped guard does: 'relearn', 'last_good' weights (frozen) or
        'pass_through' (see the module docstring); relearn_delay [s], max_relearns,
        relearn_scale (the learning gains are multiplied by it at every relearn): of 'relearn'.
    saturation_window, saturation_limit: a law whose correction keeps hitting the envelope is
        unstable (a normal run clamps at most a few steps, at impact): more than
        saturation_limit clamped steps in the last saturation_window trip the guard.
    """

    max_correction: tuple = param((0.1, 0.5), 'bounds of |phi_p| [m] and |phi_f| [m or m/s]',
                                  low=0.0, open_low=True, high=1e9)
    max_rate: tuple = param((0.025, 0.1), 'largest change of phi_p, phi_f per control step',
                            low=0.0, open_low=True, high=1e9)
    max_health: float = param(100.0, "health measure of the law (a network's weight norm) "
                              'above which it has diverged', low=0.0, open_low=True, high=1e9)
    fallback: str = param('relearn', 'after divergence: relearn (pass through, then learn '
                          'again from the initial weights), last_good weights (frozen) or '
                          'pass_through', choices=FALLBACKS)
    relearn_delay: float = param(1.0, "pass-through time before 'relearn' learns again",
                                 unit='s', low=0.0, high=3600.0)
    max_relearns: int = param(3, "trips after which 'relearn' stays in pass-through", low=0,
                              high=1000)
    relearn_scale: float = param(0.5, "factor on the learning gains at every 'relearn'",
                                 low=0.0, open_low=True, high=1.0)
    saturation_window: int = param(100, 'steps over which saturation is counted', low=1,
                                   high=100000)
    saturation_limit: int = param(20, 'the guard trips when the envelope clamped phi in more '
                                  'than this many of the last saturation_window steps',
                                  low=0, high=100000)

    def __post_init__(self):
        """Validate the bounds."""
        check(self)


class CorrectionEnvelope:
    """Clamps phi = (phi_p, phi_f) in magnitude and rate; counts what it clamps."""

    def __init__(self, config=EnvelopeConfig()):
        """Start from phi = 0."""
        self.config = config
        self.previous = None  # the first output has no rate to limit (e.g. a warm start)
        self.clamped = 0
        self.rate_clamped = 0
        self.saturated = False  # the last apply() clamped

    def apply(self, phi):
        """Return phi within the envelope (unchanged, bit for bit, when inside it: ``clamp``)."""
        clamps = self.clamped + self.rate_clamped
        out = []
        has_previous = self.previous is not None
        previous = self.previous or (0.0, 0.0)
        for value, prev, bound, rate in zip(phi, previous, self.config.max_correction,
                                            self.config.max_rate):
            value, clamped, rate_clamped = clamp(value, has_previous, prev, bound, rate)
            self.clamped += clamped
            self.rate_clamped += rate_clamped
            out.append(value)
        self.previous = (out[0], out[1])
        self.saturated = self.clamped + self.rate_clamped != clamps
        return self.previous


class DivergenceGuard:
    """Keeps the law's last good state and trips on a non-finite output or bad health."""

    def __init__(self, config=EnvelopeConfig()):
        """Not tripped; no good state yet (``remember`` takes it)."""
        self.config = config
        self.tripped = False
        self.reason = ''
        self.trip_count = 0
        self.good = None

    def healthy(self, health):
        """Return True if a health measure (``Law.health``) is finite and within the bound."""
        return healthy(self.config.max_health, health)

    def remember(self, law):
        """Take the law's current state as the last good one."""
        self.good = law.state()

    def trip(self, law, reason):
        """Trip: record the reason; with fallback 'last_good' restore the last good state."""
        self.tripped, self.reason = True, reason
        self.trip_count += 1
        if self.config.fallback == 'last_good' and self.good is not None:
            law.load_state(self.good)

    def rearm(self):
        """Watch again after a 'relearn' pause (the trip count and reason are kept)."""
        self.tripped = False


@kernel
def clamp(value, has_previous, previous, bound, rate):
    """Return (value, clamped, rate_clamped): one output of phi within its bound and rate."""
    clamped = rate_clamped = 0
    if value > bound or value < -bound:
        value = bound if value > 0.0 else -bound
        clamped = 1
    if has_previous and (value - previous > rate or previous - value > rate):
        value = previous + rate if value > previous else previous - rate
        rate_clamped = 1
    return value, clamped, rate_clamped


@kernel
def healthy(max_health, health):
    """Return True if a health measure is finite and at most ``max_health``."""
    return math.isfinite(health) and health <= max_health


@kernel
def window_push(ring, window, value):
    """Push value (0.0 or 1.0) into the ring of the last len(ring) values; return their sum.

    window: [next index, values held, their sum] (all zero: empty).
    """
    head = int(window[0])
    if window[1] == len(ring):
        window[2] -= ring[head]
    else:
        window[1] += 1.0
    ring[head] = value
    window[2] += value
    window[0] = float((head + 1) % len(ring))
    return window[2]
