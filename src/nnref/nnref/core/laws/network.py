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

from collections import namedtuple
from dataclasses import dataclass
import math
import random

from nnref.core.kernel import kernel
from nnref.core.laws.base import (
    clear,
    CONTACT,
    FD,
    FX,
    gains_tuple,
    KernelLaw,
    LawKernel,
    RAY,
    residuals,
    RVY,
    RY,
    sample_tuple,
    VY,
    Y,
)
from nnref.core.network import (
    forward,
    momentum_step,
    network_health,
    NetworkConfig,
    NeuralNetwork,
    nlms_steps,
    restart,
)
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
    u = [0.0] * (6 if direction_scale is None else 7)
    fill_inputs(u, sample_tuple(sample), scaling_tuple(scaling),
                1.0 if direction_scale is None else direction_scale)
    return u


def scaling_tuple(s):
    """Return the ``InputScaling`` as the tuple ``fill_inputs`` takes."""
    return (float(s.position), float(s.velocity), float(s.acceleration), float(s.force),
            float(s.error), float(s.error_rate))


@kernel
def fill_inputs(u, s, scaling, direction_scale):
    """Write the network input of the sample tuple s into u (6 or 7 long: ``network_inputs``)."""
    position, velocity, acceleration, force, error, error_rate = scaling
    u[0] = s[RY] / position
    u[1] = s[RVY] / velocity
    u[2] = s[RAY] / acceleration
    u[3] = (s[FD] - s[FX]) / force
    u[4] = (s[RY] - s[Y]) / error
    u[5] = (s[RVY] - s[VY]) / error_rate
    if len(u) > 6:
        u[6] = math.tanh(s[RVY] / direction_scale)


NnrefState = namedtuple('NnrefState', 'net u prev misc w1 w2')
"""The state of nnref's law for its kernels: the network (``NetworkData``), its input, the
previous sample (a sample tuple), misc (``MISC``) and the initial weights (W1 random
features, W2 zero)."""
MISC = ('has_previous', 'force_output', 'theta_p', 'theta_f', 'scale', 'signal_p', 'signal_f')
HAS_PREVIOUS, FORCE_OUTPUT, THETA_P, THETA_F, SCALE, SIGNAL_P, SIGNAL_F = range(len(MISC))


def nnref_params(config):
    """Return the constants of nnref's law (``nnref_step``) from a ``CompensatorConfig``."""
    lc = config.learning
    return (*lc.tracker_gains, lc.tracker_leak, *lc.map_rates, lc.force_rate,
            lc.normalization, lc.direction_scale, 1.0 if lc.free_space_learning else 0.0,
            config.period, gains_tuple(config.gains), scaling_tuple(config.scaling))


@kernel
def nnref_step(p, st, s, learn):
    """Learn from the previous step's residuals if ``learn``; return phi of this step.

    The kernel of ``NnrefLaw.step`` (module docstring); p: ``nnref_params``; st:
    ``NnrefState``; s: the sample tuple.
    """
    gain_p, gain_f, leak, rate_p, rate_f, rate_force = p[0], p[1], p[2], p[3], p[4], p[5]
    eps, direction_scale, free_space_learning, period, g, scaling = (p[6], p[7], p[8], p[9],
                                                                    p[10], p[11])
    net, prev, misc = st.net, st.prev, st.misc
    scale = misc[SCALE]
    if learn and misc[HAS_PREVIOUS] != 0.0 and net.flags[0] != 0.0:
        r_p, r_f = residuals(prev, s, g, period)
        if prev[CONTACT] == 0.0 and free_space_learning == 0.0:
            r_f = 0.0
        k_p = g[2] / g[0]
        k_f = g[4] / g[3]
        r_f += k_f * misc[FORCE_OUTPUT]  # the force-tracking output is not the tracker's
        misc[SIGNAL_P], misc[SIGNAL_F] = r_p, r_f
        keep = 1.0 - leak
        theta_p, theta_f = misc[THETA_P], misc[THETA_F]
        misc[THETA_P] = keep * theta_p + (scale * gain_p) * r_p
        misc[THETA_F] = keep * theta_f + (scale * gain_f) * r_f
        force_error = (prev[FD] - prev[FX]) / g[4] if prev[CONTACT] != 0.0 else 0.0
        nlms_steps(net, (theta_p + r_p / k_p, theta_f + r_f / k_f, force_error),
                   (scale * rate_p, scale * rate_f, scale * rate_force), eps)
        momentum_step(net, 0.0)
    fill_inputs(st.u, s, scaling, direction_scale)
    forward(net, st.u)
    force_output = net.phi[2] if s[CONTACT] != 0.0 else 0.0
    for i in range(len(prev)):
        prev[i] = s[i]
    misc[HAS_PREVIOUS], misc[FORCE_OUTPUT] = 1.0, force_output
    return net.phi[0] + misc[THETA_P], net.phi[1] + misc[THETA_F] + force_output


@kernel
def nnref_reset(p, st, scale):
    """Return to the initial state (W1 the initial features, the rest zero), gains x scale."""
    restart(st.net, st.w1, st.w2)
    clear(st.misc, SCALE, scale)


class NnrefLaw(KernelLaw):
    """nnref's law: impedance residuals, trackers, a normalized-LMS network (module doc)."""

    SECTIONS = {'network': NetworkConfig, 'learning': LearningConfig, 'scaling': InputScaling}
    velocity_channel = True
    KERNEL = LawKernel(nnref_step, network_health, nnref_reset)
    SIGNALS = (SIGNAL_P, SIGNAL_F)

    def __init__(self, config, scale=1.0):
        """Create the network (7 inputs, 3 outputs): W1 random features, W2 zero.

        scale multiplies the trackers' gains and the network's rates (a 'relearn' fallback).
        """
        super().__init__(config, scale)
        lc, nc = config.learning, config.network
        self.network = NeuralNetwork(type(nc)(hidden=nc.hidden, learning_rates=(0.0,) * 3,
                                              momentum=0.0, init_scale=0.0, seed=nc.seed,
                                              inputs=7, outputs=3))
        rng = random.Random(nc.seed)
        s = lc.feature_scale
        w1 = [[rng.uniform(-s, s) for _ in row] for row in self.network.w1]
        self.network.set_weights(w1, [[0.0] * len(row) for row in self.network.w2])
        self.params = nnref_params(config)
        self._initial = self.network.weights()
        self._u, self._prev = [0.0] * 7, [0.0] * 15
        self._misc = [0.0] * len(MISC)
        self._misc[SCALE] = scale

    @property
    def theta(self):
        """The tracker states (phi_p, phi_f)."""
        return (self._misc[THETA_P], self._misc[THETA_F])

    @theta.setter
    def theta(self, value):
        self._misc[THETA_P], self._misc[THETA_F] = value

    def kernel_state(self):
        """Return the ``NnrefState`` of this law (its own lists)."""
        return NnrefState(self.network.data, self._u, self._prev, self._misc, *self._initial)

    def state(self):
        """Return the network's weights (format ``nnref-weights-1``; trackers start at 0)."""
        return self.network.state()

    def load_state(self, state):
        """Take weights of format ``nnref-weights-1`` (``NeuralNetwork.load_state``)."""
        self.network.load_state(state)

