"""Neural reference compensation: the network acts only on the desired trajectory (eqs. 10-25).

The compensator sits in front of the sealed controller. It reads the raw desired trajectory
and the robot's sensors, learns online, and hands the controller a rewritten reference. The
controller's law stays exactly eq. (10) with phi = 0; the rewritten reference makes it compute
what eq. (10) gives with the network outputs phi_p, phi_f:

    y reference  y'_d = y_d + phi_p           ->  K_p (eps + phi_p)         (eq. 10, V_p)
    x, contact   x'_e velocity + phi_f        ->  B (E_dot + phi_f)         (eq. 10, V_f)
    x, free      x'_e position + phi_f        ->  K (E + phi_f)             (eq. 10, V_f)
"""

from dataclasses import dataclass, replace
import math

from nnref.core.controller import ImpedanceGains
from nnref.core.envelope import CorrectionEnvelope, DivergenceGuard, EnvelopeConfig
from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.network import NetworkConfig, NeuralNetwork
from nnref.core.schema import check, param, section
from nnref.core.timing import period_param
from nnref.core.weights import read_weights, write_weights

MODES = ('learn', 'frozen', 'off')
CONTACT_SIGNALS = ('force_error', 'force_rate', 'force_pd')


def rewrite_reference(raw, phi_p, phi_f, in_contact):
    """Map (raw reference, phi) to the reference the sealed controller gets (eq. 10).

    phi_p [m] shifts the desired y position; phi_f shifts the x reference: its position [m] in
    free space, its velocity [m/s] in contact space.
    """
    if in_contact:
        return replace(raw, y=raw.y + phi_p, vx=raw.vx + phi_f)
    return replace(raw, y=raw.y + phi_p, x=raw.x + phi_f)


@dataclass(frozen=True)
class TrainingSignalConfig:
    """Constants of the training signals of eqs. (19)-(22).

    Position direction (from eq. 18): v_p = [eps_dd] + (B eps_dot + K eps) / M.
    Force direction, free space (eq. 21): v_f = [E_dd] + (b E_dot + k E + F_d) / m.
    Force direction, contact (eqs. 19 and 22): v_f = F_d - F_e ('force_error', eq. 19),
    dF_d/dt - dF_e/dt ('force_rate', eq. 22 as printed) or, by default, their combination
    (F_d - F_e) + rate_gain (dF_d/dt - dF_e/dt) ('force_pd', eq. 19 + rate_gain * eq. 22):
    eq. 19 alone makes the network a pure integrator of the force error that diverges above
    small learning rates; the rate term adds damping (see docs/paper_map.md).
    The bracketed acceleration terms are finite differences of the measured velocity errors
    and are used when ``acceleration_terms`` is true. v_f in free space is multiplied by
    ``free_space_scale`` (default B / K = 100 / 2500): phi_f acts through K in free space but
    through B in contact, and the scale gives both phases the same learning-loop gain.
    The gains M, B, K, m, b, k are the controller's published gains (``CompensatorConfig.gains``:
    the integrator knows them; the controller does not know the network).
    """

    contact_signal: str = param('force_pd', 'v_f in contact: eq. (19), eq. (22) or both',
                                choices=CONTACT_SIGNALS)
    acceleration_terms: bool = param(True, 'include finite-difference acceleration errors in v')
    free_space_scale: float = param(0.04, 'scale of v_f in free space', low=0.0, open_low=True,
                                    high=1e9)
    rate_gain: float = param(0.015, "gain of the force-rate term of 'force_pd'", unit='s',
                             low=0.0, high=1e9)

    def __post_init__(self):
        """Validate the training-signal constants."""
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


@dataclass(frozen=True)
class CompensatorConfig:
    """Configuration of the reference compensator.

    mode: 'learn' (learn online and compensate), 'frozen' (compensate with the current
        weights, no learning), 'off' (learning off: the raw trajectory passes unchanged).
    gains: the sealed controller's published impedance gains (the training signal's M, B, K).
    contact_threshold: contact space when the measured F_x exceeds it [N]; set it to the
        sealed controller's published threshold.
    link_lengths: used for forward kinematics of the measured joint angles.
    envelope: bounds of phi and its rate, weight-norm bound and divergence fallback.
    """

    mode: str = param('learn', 'learn, frozen (no learning) or off (raw trajectory passes)',
                      choices=MODES)
    network: NetworkConfig = section(NetworkConfig, 'the network of eqs. (23)-(26)')
    gains: ImpedanceGains = section(ImpedanceGains, "the controller's published gains")
    training: TrainingSignalConfig = section(TrainingSignalConfig, 'training signals')
    scaling: InputScaling = section(InputScaling, 'network input scales')
    contact_threshold: float = param(0.5, 'contact space when the measured F_x exceeds it',
                                     unit='N', low=0.0, high=1e9)
    link_lengths: tuple = param((0.4, 0.4), 'link lengths for the forward kinematics of the '
                                'measured joints', unit='m', low=1e-3, high=10.0)
    period: float = period_param()
    envelope: EnvelopeConfig = section(EnvelopeConfig, 'correction envelope (read-only)')

    def __post_init__(self):
        """Validate the configuration."""
        check(self)
        if self.network.inputs != 6 or self.network.outputs != 2:
            raise ValueError('the compensator network has 6 inputs and 2 outputs')


class ReferenceCompensator:
    """Online neural compensation at the desired-trajectory level."""

    def __init__(self, config=CompensatorConfig()):
        """Create the network with seeded initial weights."""
        self.config = config
        self.network = NeuralNetwork(config.network)
        self._kin = TwoLinkArm(TwoLinkParameters(link_lengths=config.link_lengths))
        self._previous = None  # (eps_dot, E_dot, F_d - F_e) of the last step
        self.phi = (0.0, 0.0)  # (phi_p, phi_f)
        self.training_signal = (0.0, 0.0)
        self.in_contact = False
        self.envelope = CorrectionEnvelope(config.envelope)
        self.guard = DivergenceGuard(config.envelope)
        self.guard.remember(self.network)

    def step(self, measurement, raw, desired_force):
        """Return the rewritten reference for one control step and update the network.

        measurement: ``Measurement`` of this step; raw: the raw desired ``ReferencePoint`` of
        this step; desired_force: F_d [N]. The training signal of this step judges the output
        of the previous step, so the update (eq. 25) uses the previous forward pass, then the
        network is evaluated at this step's input.
        """
        c = self.config
        if c.mode == 'off':
            return raw
        q1, q2 = measurement.q
        qd1, qd2 = measurement.qd
        fx = measurement.force[0]
        x, y, j11, j12, j21, j22 = self._kin.kinematics(q1, q2)
        vx = j11 * qd1 + j12 * qd2
        vy = j21 * qd1 + j22 * qd2
        eps, eps_dot = raw.y - y, raw.vy - vy
        big_e, big_e_dot = raw.x - x, raw.vx - vx
        force_error = desired_force - fx
        contact = fx > c.contact_threshold
        v = self._training_signal(eps, eps_dot, big_e, big_e_dot, force_error, contact,
                                  desired_force)
        self._previous = (eps_dot, big_e_dot, force_error)
        self.training_signal = v
        guard = self.guard
        if c.mode == 'learn' and self.network._input is not None and not guard.tripped:
            self.network.update(v)
            if guard.healthy(self.network.w1, self.network.w2):
                guard.remember(self.network)
            else:
                guard.trip(self.network, 'weights not finite or above the norm bound')
        self.in_contact = contact
        if guard.tripped and c.envelope.fallback == 'pass_through':
            self.phi = self.envelope.apply((0.0, 0.0))
            return rewrite_reference(raw, self.phi[0], self.phi[1], contact)
        s = c.scaling
        u = (raw.y / s.position, raw.vy / s.velocity, raw.ay / s.acceleration,
             force_error / s.force, eps / s.error, eps_dot / s.error_rate)
        phi = self.network.forward(u)
        if not (math.isfinite(phi[0]) and math.isfinite(phi[1])):
            if not guard.tripped:
                guard.trip(self.network, 'network output not finite')
            phi = (0.0, 0.0)
        phi_p, phi_f = self.phi = self.envelope.apply(phi)
        return rewrite_reference(raw, phi_p, phi_f, contact)

    def _training_signal(self, eps, eps_dot, big_e, big_e_dot, force_error, contact, f_d):
        """Return v = [v_position, v_force] of eqs. (19)-(22)."""
        t, g = self.config.training, self.config.gains
        prev = self._previous
        use_acc = t.acceleration_terms and prev is not None
        inv_dt = 1.0 / self.config.period
        v_p = (g.position_damping * eps_dot + g.position_stiffness * eps) / g.position_mass
        if use_acc:
            v_p += (eps_dot - prev[0]) * inv_dt
        if not contact:
            v_f = (g.force_damping * big_e_dot + g.free_space_stiffness * big_e
                   + f_d) / g.force_mass
            if use_acc:
                v_f += (big_e_dot - prev[1]) * inv_dt
            v_f *= t.free_space_scale
        elif t.contact_signal == 'force_error':
            v_f = force_error
        elif t.contact_signal == 'force_pd':
            v_f = force_error
            if prev is not None:
                v_f += t.rate_gain * (force_error - prev[2]) * inv_dt
        else:
            v_f = 0.0 if prev is None else (force_error - prev[2]) * inv_dt
        return (v_p, v_f)

    def save_weights(self, path):
        """Write the network weights and shape to a JSON file atomically (warm start).

        Raises OSError (a full disk, ...) with an existing file left unchanged; see
        ``nnref.core.weights.write_weights``.
        """
        write_weights(path, self.config.network, *self.network.weights())

    def load_weights(self, path):
        """Load weights saved by ``save_weights``; ValueError (one line) on a bad file.

        The file is read strictly (``nnref.core.weights.read_weights``: size, numbers, shape)
        and its weights must be within the envelope's weight-norm bound; on any problem the
        current weights stay.
        """
        w1, w2 = read_weights(path, self.config.network)
        if not self.guard.healthy(w1, w2):
            raise ValueError(f'weights in {path} exceed the weight-norm bound '
                             f'{self.config.envelope.max_weight_norm}')
        self.network.set_weights(w1, w2)
        self.guard.remember(self.network)
