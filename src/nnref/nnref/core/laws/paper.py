"""The paper's law as printed (method 'paper'), Sec. IV: eqs. (18)-(22), (25), (26).

Training signals of eqs. (18), (21) and, in contact, eq. (19) or eq. (22); back-propagation
with momentum, eq. (25), of the network of eqs. (23)-(26); phi_f switches its meaning with the
contact state as eq. (10) writes it (``velocity_channel`` False). The inputs are those of
``nnref.core.laws.network.network_inputs``.
"""

from dataclasses import dataclass, replace

from nnref.core.laws.base import Law
from nnref.core.laws.network import InputScaling, network_inputs
from nnref.core.network import NetworkConfig, NeuralNetwork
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


class PaperLaw(Law):
    """The paper as printed: eqs. (18)-(22) and (25), phi_f switching with eq. (10)."""

    SECTIONS = {'network': NetworkConfig, 'training': TrainingSignalConfig,
                'scaling': InputScaling}
    velocity_channel = False

    def __init__(self, config, scale=1.0):
        """Create the network of ``config.network`` (6 inputs, 2 outputs), rates x scale."""
        super().__init__(config, scale)
        net = config.network
        self.network = NeuralNetwork(replace(net, learning_rates=tuple(
            scale * rate for rate in net.learning_rates)))
        self._previous = None  # (eps_dot, E_dot, F_d - F_e) of the last step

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

    def health(self):
        """Return the Frobenius norm of the network's weights."""
        return self.network.norm()

    def state(self):
        """Return the network's weights (format ``nnref-weights-1``)."""
        return self.network.state()

    def load_state(self, state):
        """Take weights of format ``nnref-weights-1`` (``NeuralNetwork.load_state``)."""
        self.network.load_state(state)
