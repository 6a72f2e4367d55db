"""The learning laws behind ``ReferenceCompensator``: the paper's network and nnref's network.

Both laws see, at every control step, a ``Sample``: the raw desired point, the measured tool
state and force, F_d and the contact decision the sealed controller makes from the same force
reading. They return the correction phi = (phi_p, phi_f) of this step and learn from what the
previous step's correction did.

``PaperLaw`` is the paper as printed (Sec. IV): training signals of eqs. (18), (21) and, in
contact, eq. (19) or eq. (22); back-propagation with momentum, eq. (25); phi_f switches its
meaning with the contact state as eq. (10) writes it.

``NnrefLaw`` is nnref's default (beyond the paper; docs/paper_map.md measures each part):

- the training signal is the residual of the controller's own impedance law over the last
  step, eqs. (15), (18) and (21): with the raw reference, the measured acceleration and the
  gains the controller publishes, r = D-hat*^-1 Delta F - (B/M) phi_f in x and
  r = D-hat*^-1 Delta F - (K/M) phi_p in y. It is a static function of the correction that was
  applied, with the same gain in free space and in contact, whatever the wall stiffness;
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
"""

import math
import random
from typing import NamedTuple

from nnref.core.network import NeuralNetwork


class Sample(NamedTuple):
    """What the compensator knows at one control step (SI units, base frame).

    raw: the raw desired ``ReferencePoint``; x, y, vx, vy: measured tool position and velocity;
    fx: measured contact force along x; f_d: desired force; contact: the controller's contact
    decision from the same reading (fx > contact threshold).
    """

    raw: object
    x: float
    y: float
    vx: float
    vy: float
    fx: float
    f_d: float
    contact: bool


def impedance_residuals(prev, now, gains, period):
    """Return (r_p, r_f) [m/s^2]: the residuals of eq. (10)'s law over the step prev -> now.

    r_p = eps_dd + (B eps_dot + K eps) / M                 (eq. 18, y)
    r_f = E_dd + (F_d - F_e + B E_dot) / m                 (eq. 15, x, contact)
    r_f = E_dd + (F_d + B E_dot + K E) / m                 (eq. 21, x, free space)
    with the raw reference, the state and force at ``prev`` and the measured acceleration
    (now - prev) / period; the branch is the one the controller used at ``prev``.
    """
    g, r = gains, prev.raw
    ax, ay = (now.vx - prev.vx) / period, (now.vy - prev.vy) / period
    r_p = (r.ay - ay) + (g.position_damping * (r.vy - prev.vy)
                         + g.position_stiffness * (r.y - prev.y)) / g.position_mass
    if prev.contact:
        r_f = (r.ax - ax) + (prev.f_d - prev.fx + g.force_damping * (r.vx - prev.vx)) / \
            g.force_mass
    else:
        r_f = (r.ax - ax) + (prev.f_d + g.force_damping * (r.vx - prev.vx)
                             + g.free_space_stiffness * (r.x - prev.x)) / g.force_mass
    return r_p, r_f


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


class PaperLaw:
    """The paper as printed: eqs. (18)-(22) and (25), phi_f switching with eq. (10)."""

    velocity_channel = False

    def __init__(self, config):
        """Create the network of ``config.network`` (6 inputs, 2 outputs)."""
        self.config = config
        self.network = NeuralNetwork(config.network)
        self.training_signal = (0.0, 0.0)
        self._previous = None  # (eps_dot, E_dot, F_d - F_e) of the last step

    def reset(self):
        """Restart from the initial weights."""
        self.__init__(self.config)

    def step(self, sample, learn):
        """Learn from the previous output (eq. 25) if ``learn``; return phi of this step."""
        c = self.config
        r = sample.raw
        eps, eps_dot = r.y - sample.y, r.vy - sample.vy
        big_e, big_e_dot = r.x - sample.x, r.vx - sample.vx
        force_error = sample.f_d - sample.fx
        v = self._signal(eps, eps_dot, big_e, big_e_dot, force_error, sample)
        self._previous = (eps_dot, big_e_dot, force_error)
        self.training_signal = v
        if learn and self.network.has_forward():
            self.network.update(v)
        return tuple(self.network.forward(network_inputs(sample, c.scaling)))

    def _signal(self, eps, eps_dot, big_e, big_e_dot, force_error, sample):
        """Return v = [v_position, v_force] of eqs. (18), (19)/(22) and (21)."""
        t, g = self.config.training, self.config.gains
        prev = self._previous
        use_acc = t.acceleration_terms and prev is not None
        inv_dt = 1.0 / self.config.period
        v_p = (g.position_damping * eps_dot + g.position_stiffness * eps) / g.position_mass
        if use_acc:
            v_p += (eps_dot - prev[0]) * inv_dt
        if not sample.contact:
            v_f = (g.force_damping * big_e_dot + g.free_space_stiffness * big_e
                   + sample.f_d) / g.force_mass
            if use_acc:
                v_f += (big_e_dot - prev[1]) * inv_dt
        elif t.contact_signal == 'force_error':
            v_f = force_error
        else:
            v_f = 0.0 if prev is None else (force_error - prev[2]) * inv_dt
        return (v_p, v_f)


class NnrefLaw:
    """nnref's law: impedance residuals, trackers, a normalized-LMS network (module doc)."""

    velocity_channel = True

    def __init__(self, config):
        """Create the network (7 inputs, 3 outputs): W1 random features, W2 zero."""
        self.config = config
        lc, nc = config.learning, config.network
        self.network = NeuralNetwork(type(nc)(hidden=nc.hidden, learning_rates=(0.0,) * 3,
                                              momentum=0.0, init_scale=0.0, seed=nc.seed,
                                              inputs=7, outputs=3))
        rng = random.Random(nc.seed)
        s = lc.feature_scale
        w1 = [[rng.uniform(-s, s) for _ in row] for row in self.network.w1]
        self.network.set_weights(w1, [[0.0] * len(row) for row in self.network.w2])
        self.theta = (0.0, 0.0)  # tracker states (phi_p, phi_f)
        self.training_signal = (0.0, 0.0)
        self._previous = None  # (sample, applied force-tracking output, theta) of last step

    def reset(self):
        """Restart from the initial weights, trackers at zero."""
        self.__init__(self.config)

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
            self.theta = (keep * theta[0] + lc.tracker_gains[0] * r_p,
                          keep * theta[1] + lc.tracker_gains[1] * r_f)
            force_error = (prev.f_d - prev.fx) / g.force_damping if prev.contact else 0.0
            needed = (theta[0] + r_p / k_p, theta[1] + r_f / k_f, force_error)
            net.normalized_update(needed, lc.map_rates + (lc.force_rate,), lc.normalization)
        out = net.forward(network_inputs(sample, c.scaling, lc.direction_scale))
        force_output = out[2] if sample.contact else 0.0
        self._previous = (sample, force_output, self.theta)
        return (out[0] + self.theta[0], out[1] + self.theta[1] + force_output)
