"""Correction envelope and divergence guard of the reference compensator (ROS-free).

The compensator's own protection, before anything reaches the sealed controller:

- ``CorrectionEnvelope`` clamps |phi| and its change per control step to configured bounds
  (per output [phi_p, phi_f]); clamping is counted. Inside the bounds phi passes unchanged,
  bit for bit.
- ``DivergenceGuard`` watches the network: non-finite weights or outputs, or a weight norm
  above ``max_weight_norm``, trip it. Tripped, learning is frozen and the compensator falls
  back to the last good weights ('last_good'), passes the raw trajectory through
  ('pass_through', until restart) or passes it through for ``relearn_delay`` and then learns
  again from the initial weights ('relearn', the default; after ``max_relearns`` trips it
  stays in pass-through). Restoring saturated "last good" weights would keep phi pinned.

The defaults never bind a normal run (the compensated 20 s run stays below a tenth of each).
"""

from dataclasses import dataclass
from itertools import chain
import math
from operator import mul

from nnref.core.schema import check, param

FALLBACKS = ('relearn', 'last_good', 'pass_through')


@dataclass(frozen=True)
class EnvelopeConfig:
    """Bounds of the correction and of the network.

    max_correction: (|phi_p| [m], |phi_f| [m in free space, m/s in contact]) bounds.
    max_rate: largest change of (phi_p, phi_f) per control step.
    max_weight_norm: Frobenius norm of all weights above which the network has diverged.
    fallback: what a tripped guard does: 'relearn', 'last_good' weights (frozen) or
        'pass_through' (see the module docstring); relearn_delay [s], max_relearns: of
        'relearn'.
    """

    max_correction: tuple = param((0.1, 0.5), 'bounds of |phi_p| [m] and |phi_f| [m or m/s]',
                                  low=0.0, open_low=True, high=1e9)
    max_rate: tuple = param((0.025, 0.1), 'largest change of phi_p, phi_f per control step',
                            low=0.0, open_low=True, high=1e9)
    max_weight_norm: float = param(100.0, 'weight norm above which the network has diverged',
                                   low=0.0, open_low=True, high=1e9)
    fallback: str = param('relearn', 'after divergence: relearn (pass through, then learn '
                          'again from the initial weights), last_good weights (frozen) or '
                          'pass_through', choices=FALLBACKS)
    relearn_delay: float = param(1.0, "pass-through time before 'relearn' learns again",
                                 unit='s', low=0.0, high=3600.0)
    max_relearns: int = param(3, "trips after which 'relearn' stays in pass-through", low=0,
                              high=1000)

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

    def apply(self, phi):
        """Return phi within the envelope (unchanged, bit for bit, when inside it)."""
        out = []
        previous = self.previous or (None, None)
        for value, prev, bound, rate in zip(phi, previous, self.config.max_correction,
                                            self.config.max_rate):
            if value > bound or value < -bound:
                value = bound if value > 0.0 else -bound
                self.clamped += 1
            if prev is not None and (value - prev > rate or prev - value > rate):
                value = prev + rate if value > prev else prev - rate
                self.rate_clamped += 1
            out.append(value)
        self.previous = (out[0], out[1])
        return self.previous


def weight_norm(w1, w2):
    """Return the Frobenius norm of all weights (inf/nan when one is not finite)."""
    return math.sqrt(sum(sum(map(mul, row, row)) for row in chain(w1, w2)))


class DivergenceGuard:
    """Keeps the last good weights and trips on non-finite or exploding weights/outputs."""

    def __init__(self, config=EnvelopeConfig()):
        """Not tripped; no good weights yet (``remember`` takes them)."""
        self.config = config
        self.tripped = False
        self.reason = ''
        self.trip_count = 0
        self.good = None

    def healthy(self, norm):
        """Return True if a weight norm (``weight_norm``) is finite and within the bound."""
        return math.isfinite(norm) and norm <= self.config.max_weight_norm

    def remember(self, network):
        """Take a copy of the network's current weights as the last good ones."""
        self.good = network.weights()

    def trip(self, network, reason):
        """Trip: record the reason; with fallback 'last_good' restore the last good weights."""
        self.tripped, self.reason = True, reason
        self.trip_count += 1
        if self.config.fallback == 'last_good' and self.good is not None and network is not None:
            network.set_weights(*self.good)

    def rearm(self):
        """Watch again after a 'relearn' pause (the trip count and reason are kept)."""
        self.tripped = False
