"""nnref's network law (method 'network'): impedance residuals, trackers, normalized LMS.

Beyond the paper (docs/paper_map.md measures each part):

- the training signal is the residual of the controller's own impedance law over the last
  step, eqs. (15), (18) and (21) (``nnref.core.laws.base.impedance_residuals``): with the raw
  reference, the measured acceleration and the gains the controller publishes,
  r = D-hat*^-1 Delta F - (B/M) phi_f in x and r = D-hat*^-1 Delta F - (K/M) phi_p in y. It is
  a static function of the correction that was applied, with the same gain in free space and in
  contact, whatever the wall stiffness;
- phi_f always shifts the velocity of the x reference, in free space too, so it keeps its
  meaning (and its effect B phi_f / M on the controller's acceleration command) across every
  contact switch;
- a fast tracker per direction (a leaky integrator of the residual) cancels what the network
  has not learned yet; the network learns, by normalized LMS on all its weights, the
  correction that was needed (the tracker's share plus what was still missing), so it takes
  over from the tracker; a third output learns, slowly, the velocity offset that makes
  F_e = F_d on a wall that moves under the task (eq. 19 as a slow feed-forward), which the
  tracker does not see;
- no learning of phi_f in free space, so the approach and the impact are the controller's own.

The input features of both network laws (``network_inputs``, ``InputScaling``) are here.
"""

from dataclasses import dataclass
import math
import random

from nnref.core.laws.base import impedance_residuals, Law
from nnref.core.network import NetworkConfig, NeuralNetwork
from nnref.core.schema import check, param


@dataclass(frozen=True)
class LearningConfig:
    """Constants of nnref's law (method 'network'; module docstring).

    tracker_gains: per step, the tracker moves (phi_p, phi_f) by this times the residual
        [m or m/s per m/s^2]; with the residual's gain K/M = B/M = 100 /s^2 the loop gain per
        step is 100 times it (below 0.62 stays stable with up to 2 steps of reference latency).
    tracker_leak: fraction of the tracker state given back to the network per step.
    map_rates: normalized-LMS rates of the network's (phi_p, phi_f) outputs: the fraction of
        the needed correction learned per step at the current input.
    force_rate: the same for the force-tracking output (F_d - F_e) / B in contact.
    normalization: eps of the normalized LMS step (keeps it finite at zero gradient).
    feature_scale: W1 is drawn uniformly in [-s, s] (random features), W2 starts at zero.
    direction_scale: the direction input is tanh(yd_d / direction_scale) [m/s].
    free_space_learning: learn phi_f in free space too (eq. 21).
    """

    tracker_gains: tuple = param((0.004, 0.003), 'tracker step per residual (y, x)', unit='s^2',
                                 low=0.0, high=1.0)
    tracker_leak: float = param(0.01, 'tracker leak per step', low=0.0, high=1.0)
    map_rates: tuple = param((0.1, 0.02), 'normalized rates of the network outputs (y, x)',
                             low=0.0, high=1.0)
    force_rate: float = param(0.01, 'normalized rate of the force-tracking output', low=0.0,
                              high=1.0)
    normalization: float = param(1e-3, 'eps of the normalized update', low=0.0,
                                 open_low=True, high=1e3)
    feature_scale: float = param(0.5, 'initial W1 uniform in [-s, s] (W2 starts at zero)',
                                 low=0.0, high=100.0)
    direction_scale: float = param(0.005, 'scale of the direction input tanh(yd_d / s)',
                                   unit='m/s', low=0.0, open_low=True, high=1e3)
    free_space_learning: bool = param(False, 'learn phi_f in free space too (eq. 21)')

    def __post_init__(self):
        """Validate the constants."""
        check(self)


@dataclass(frozen=True)
class InputScaling:
    """Scales that bring each network input to order one.

    Inputs: u = [y_d / position, yd_d / velocity, ydd_d / acceleration,
                 (F_d - F_e) / force, eps / error, eps_dot / error_rate].
    """

    position: float = param(0.1, 'input scale of y_d', unit='m', low=0.0, open_low=True,
                            high=1e9)
    velocity: float = param(0.2, 'input scale of yd_d', unit='m/s', low=0.0, open_low=True,
                            high=1e9)
    acceleration: float = param(0.5, 'input scale of ydd_d', unit='m/s^2', low=0.0,
                                open_low=True, high=1e9)
    force: float = param(20.0, 'input scale of F_d - F_e', unit='N', low=0.0, open_low=True,
                         high=1e9)
    error: float = param(0.005, 'input scale of eps', unit='m', low=0.0, open_low=True,
                         high=1e9)
    error_rate: float = param(0.05, 'input scale of eps_dot', unit='m/s', low=0.0,
                              open_low=True, high=1e9)

    def __post_init__(self):
        """Validate the scales."""
        check(self)


def network_inputs(sample, scaling, direction_scale=None):
    """Return the network input u of a sample (see ``InputScaling``).

    u = [y_d, yd_d, ydd_d, F_d - F_e, eps, eps_dot] scaled; with ``direction_scale`` the
    direction of travel tanh(yd_d / direction_scale) is appended (nnref's law).
    """
    s, r = scaling, sample.raw
    u = [r.y / s.position, r.vy / s.velocity, r.ay / s.acceleration,
         (sample.f_d - sample.fx) / s.force, (r.y - sample.y) / s.error,
         (r.vy - sample.vy) / s.error_rate]
    if direction_scale is not None:
        u.append(math.tanh(r.vy / direction_scale))
    return u



class NnrefLaw(Law):
    """nnref's law: impedance residuals, trackers, a normalized-LMS network (module doc)."""

    SECTIONS = {'network': NetworkConfig, 'learning': LearningConfig, 'scaling': InputScaling}
    velocity_channel = True

    def __init__(self, config, scale=1.0):
        """Create the network (7 inputs, 3 outputs): W1 random features, W2 zero.

        scale multiplies the trackers' gains and the network's rates (a 'relearn' fallback).
        """
        super().__init__(config, scale)
        lc = config.learning
        self._tracker_gains = tuple(scale * g for g in lc.tracker_gains)
        self._rates = tuple(scale * r for r in lc.map_rates + (lc.force_rate,))
        lc, nc = config.learning, config.network
        self.network = NeuralNetwork(type(nc)(hidden=nc.hidden, learning_rates=(0.0,) * 3,
                                              momentum=0.0, init_scale=0.0, seed=nc.seed,
                                              inputs=7, outputs=3))
        rng = random.Random(nc.seed)
        s = lc.feature_scale
        w1 = [[rng.uniform(-s, s) for _ in row] for row in self.network.w1]
        self.network.set_weights(w1, [[0.0] * len(row) for row in self.network.w2])
        self.theta = (0.0, 0.0)  # tracker states (phi_p, phi_f)
        self._previous = None  # (sample, applied force-tracking output, theta) of last step

    def step(self, sample, learn):
        """Learn from the previous step's residuals if ``learn``; return phi of this step."""
        c, lc, g = self.config, self.config.learning, self.config.gains
        net = self.network
        if learn and self._previous is not None and net.has_forward():
            prev, force_output, theta = self._previous
            r_p, r_f = impedance_residuals(prev, sample, g, c.period)
            if not prev.contact and not lc.free_space_learning:
                r_f = 0.0
            k_p = g.position_stiffness / g.position_mass
            k_f = g.force_damping / g.force_mass
            r_f += k_f * force_output  # the force-tracking output is not the tracker's business
            self.training_signal = (r_p, r_f)
            keep = 1.0 - lc.tracker_leak
            gains = self._tracker_gains
            self.theta = (keep * theta[0] + gains[0] * r_p, keep * theta[1] + gains[1] * r_f)
            force_error = (prev.f_d - prev.fx) / g.force_damping if prev.contact else 0.0
            needed = (theta[0] + r_p / k_p, theta[1] + r_f / k_f, force_error)
            net.normalized_update(needed, self._rates, lc.normalization)
        out = net.forward(network_inputs(sample, c.scaling, lc.direction_scale))
        force_output = out[2] if sample.contact else 0.0
        self._previous = (sample, force_output, self.theta)
        return (out[0] + self.theta[0], out[1] + self.theta[1] + force_output)

    def health(self):
        """Return the Frobenius norm of the network's weights."""
        return self.network.norm()

    def state(self):
        """Return the network's weights (format ``nnref-weights-1``; trackers start at 0)."""
        return self.network.state()

    def load_state(self, state):
        """Take weights of format ``nnref-weights-1`` (``NeuralNetwork.load_state``)."""
        self.network.load_state(state)
