"""The paper's law as printed (method 'paper'), Sec. IV: eqs. (18)-(22), (25), (26).

Training signals of eqs. (18), (21) and, in contact, eq. (19) or eq. (22); back-propagation
with momentum, eq. (25), of the network of eqs. (23)-(26); phi_f switches its meaning with the
contact state as eq. (10) writes it (``velocity_channel`` False). The inputs are those of
``nnref.core.laws.network.network_inputs``.
"""

from collections import namedtuple
from dataclasses import dataclass, replace

from nnref.core.kernel import kernel
from nnref.core.laws.base import (
    clear,
    CONTACT,
    FD,
    FX,
    gains_tuple,
    KernelLaw,
    LawKernel,
    RVX,
    RVY,
    RX,
    RY,
    VX,
    VY,
    X,
    Y,
)
from nnref.core.laws.network import fill_inputs, InputScaling, scaling_tuple
from nnref.core.network import (
    forward,
    momentum_step,
    network_health,
    NetworkConfig,
    NeuralNetwork,
    restart,
)
from nnref.core.schema import check, param

CONTACT_SIGNALS = ('force_error', 'force_rate')


@dataclass(frozen=True)
class TrainingSignalConfig:
    """Training signals of the paper's law (method 'paper'), eqs. (18)-(22).

    Position direction (from eq. 18): v_p = [eps_dd] + (B eps_dot + K eps) / M.
    Force direction, free space (eq. 21): v_f = [E_dd] + (b E_dot + k E + F_d) / m.
    Force direction, contact: v_f = F_d - F_e ('force_error', eq. 19) or dF_d/dt - dF_e/dt
    ('force_rate', eq. 22, backward difference). The bracketed acceleration terms are finite
    differences of the measured velocity errors, used when ``acceleration_terms`` is true.
    The gains are the controller's published gains (``CompensatorConfig.gains``).
    """

    contact_signal: str = param('force_error', "v_f in contact of method 'paper': eq. (19) "
                                'or eq. (22)', choices=CONTACT_SIGNALS)
    acceleration_terms: bool = param(True, "include finite-difference acceleration errors in "
                                     "v (method 'paper')")

    def __post_init__(self):
        """Validate the training-signal constants."""
        check(self)


PaperState = namedtuple('PaperState', 'net u misc w1 w2')
"""The state of the paper's law for its kernels: the network (``NetworkData``), its input,
misc (``MISC``) and the initial weights."""
MISC = ('has_previous', 'eps_dot', 'big_e_dot', 'force_error', 'scale', 'signal_p', 'signal_f')
HAS_PREVIOUS, EPS_DOT, BIG_E_DOT, FORCE_ERROR, SCALE, SIGNAL_P, SIGNAL_F = range(len(MISC))


def paper_params(config):
    """Return the constants of the paper's law (``paper_step``) from a ``CompensatorConfig``."""
    t, net = config.training, config.network
    return (tuple(float(r) for r in net.learning_rates), float(net.momentum),
            1.0 if t.acceleration_terms else 0.0,
            float(CONTACT_SIGNALS.index(t.contact_signal)), float(config.period),
            gains_tuple(config.gains), scaling_tuple(config.scaling))


@kernel
def paper_signal(p, s, misc, eps, eps_dot, big_e, big_e_dot, force_error):
    """Return v = [v_position, v_force] of eqs. (18), (19)/(22) and (21)."""
    acceleration_terms, contact_signal, period, g = p[2], p[3], p[4], p[5]
    has_previous = misc[HAS_PREVIOUS] != 0.0
    use_acc = acceleration_terms != 0.0 and has_previous
    inv_dt = 1.0 / period
    v_p = (g[1] * eps_dot + g[2] * eps) / g[0]
    if use_acc:
        v_p += (eps_dot - misc[EPS_DOT]) * inv_dt
    if s[CONTACT] == 0.0:
        v_f = (g[4] * big_e_dot + g[5] * big_e + s[FD]) / g[3]
        if use_acc:
            v_f += (big_e_dot - misc[BIG_E_DOT]) * inv_dt
    elif contact_signal == 0.0:
        v_f = force_error
    else:
        v_f = 0.0 if not has_previous else (force_error - misc[FORCE_ERROR]) * inv_dt
    return v_p, v_f


@kernel
def paper_step(p, st, s, learn):
    """Learn from the previous output (eq. 25) if ``learn``; return phi of this step.

    The kernel of ``PaperLaw.step``; p: ``paper_params``; st: ``PaperState``; s: the sample
    tuple.
    """
    rates, momentum, scaling = p[0], p[1], p[6]
    net, misc = st.net, st.misc
    eps, eps_dot = s[RY] - s[Y], s[RVY] - s[VY]
    big_e, big_e_dot = s[RX] - s[X], s[RVX] - s[VX]
    force_error = s[FD] - s[FX]
    v_p, v_f = paper_signal(p, s, misc, eps, eps_dot, big_e, big_e_dot, force_error)
    misc[HAS_PREVIOUS], misc[EPS_DOT], misc[BIG_E_DOT] = 1.0, eps_dot, big_e_dot
    misc[FORCE_ERROR], misc[SIGNAL_P], misc[SIGNAL_F] = force_error, v_p, v_f
    if learn and net.flags[0] != 0.0:
        scale = misc[SCALE]
        net.ev[0] = (scale * rates[0]) * v_p
        net.ev[1] = (scale * rates[1]) * v_f
        momentum_step(net, momentum)
    fill_inputs(st.u, s, scaling, 1.0)
    forward(net, st.u)
    return net.phi[0], net.phi[1]


@kernel
def paper_reset(p, st, scale):
    """Return to the initial weights (no momentum, no previous step), rates x scale."""
    restart(st.net, st.w1, st.w2)
    clear(st.misc, SCALE, scale)


class PaperLaw(KernelLaw):
    """The paper as printed: eqs. (18)-(22) and (25), phi_f switching with eq. (10)."""

    SECTIONS = {'network': NetworkConfig, 'training': TrainingSignalConfig,
                'scaling': InputScaling}
    velocity_channel = False
    KERNEL = LawKernel(paper_step, network_health, paper_reset)
    SIGNALS = (SIGNAL_P, SIGNAL_F)

    def __init__(self, config, scale=1.0):
        """Create the network of ``config.network`` (6 inputs, 2 outputs), rates x scale."""
        super().__init__(config, scale)
        net = config.network
        self.network = NeuralNetwork(replace(net, learning_rates=tuple(
            scale * rate for rate in net.learning_rates)))
        self.params = paper_params(config)
        self._initial = self.network.weights()
        self._u = [0.0] * 6
        self._misc = [0.0] * len(MISC)
        self._misc[SCALE] = scale

    def kernel_state(self):
        """Return the ``PaperState`` of this law (its own lists)."""
        return PaperState(self.network.data, self._u, self._misc, *self._initial)

    def state(self):
        """Return the network's weights (format ``nnref-weights-1``)."""
        return self.network.state()

    def load_state(self, state):
        """Take weights of format ``nnref-weights-1`` (``NeuralNetwork.load_state``)."""
        self.network.load_state(state)
