"""Neural reference compensation: the network acts only on the desired trajectory (eqs. 10-25).

The compensator sits in front of the sealed controller. It reads the raw desired trajectory
and the robot's sensors, learns online, and hands the controller a rewritten reference. The
controller's law stays exactly eq. (10) with phi = 0; the rewritten reference makes it compute
what eq. (10) gives with the network outputs phi_p, phi_f:

    y reference  y'_d = y_d + phi_p           ->  K_p (eps + phi_p)         (eq. 10, V_p)
    x, contact   x'_e velocity + phi_f        ->  B (E_dot + phi_f)         (eq. 10, V_f)
    x, free      x'_e position + phi_f        ->  K (E + phi_f)             (eq. 10, V_f)
"""

from dataclasses import dataclass, field, replace
import json
import math

from nnref.core.envelope import CorrectionEnvelope, DivergenceGuard, EnvelopeConfig
from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.network import NetworkConfig, NeuralNetwork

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
    The gains default to the controller's published gains (the integrator knows them; the
    controller does not know the network).
    """

    position_mass: float = 1.0
    position_damping: float = 20.0
    position_stiffness: float = 100.0
    force_mass: float = 1.0
    force_damping: float = 100.0
    free_space_stiffness: float = 2500.0
    contact_signal: str = 'force_pd'
    acceleration_terms: bool = True
    free_space_scale: float = 0.04
    rate_gain: float = 0.015

    def __post_init__(self):
        """Validate the training-signal constants."""
        if self.contact_signal not in CONTACT_SIGNALS:
            raise ValueError(f'contact_signal must be one of {CONTACT_SIGNALS}, '
                             f'got {self.contact_signal!r}')
        for name in ('position_mass', 'force_mass', 'free_space_scale'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'training-signal {name} must be > 0: {getattr(self, name)}')
        if not self.rate_gain >= 0.0:
            raise ValueError(f'training-signal rate_gain must be >= 0 s: {self.rate_gain}')


@dataclass(frozen=True)
class InputScaling:
    """Scales that bring each network input to order one.

    Inputs: u = [y_d / position, yd_d / velocity, ydd_d / acceleration,
                 (F_d - F_e) / force, eps / error, eps_dot / error_rate].
    """

    position: float = 0.1
    velocity: float = 0.2
    acceleration: float = 0.5
    force: float = 20.0
    error: float = 0.005
    error_rate: float = 0.05

    def __post_init__(self):
        """Validate the scales."""
        for name in ('position', 'velocity', 'acceleration', 'force', 'error', 'error_rate'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'input scale {name} must be > 0: {getattr(self, name)}')


@dataclass(frozen=True)
class CompensatorConfig:
    """Configuration of the reference compensator.

    mode: 'learn' (learn online and compensate), 'frozen' (compensate with the current
        weights, no learning), 'off' (learning off: the raw trajectory passes unchanged).
    contact_threshold: contact space when the measured F_x exceeds it [N]; set it to the
        sealed controller's published threshold.
    kinematics: link data used for forward kinematics of the measured joint angles.
    envelope: bounds of phi and its rate, weight-norm bound and divergence fallback.
    """

    mode: str = 'learn'
    network: NetworkConfig = field(default_factory=NetworkConfig)
    training: TrainingSignalConfig = field(default_factory=TrainingSignalConfig)
    scaling: InputScaling = field(default_factory=InputScaling)
    contact_threshold: float = 0.5
    kinematics: TwoLinkParameters = field(default_factory=TwoLinkParameters)
    period: float = 0.005
    envelope: EnvelopeConfig = field(default_factory=EnvelopeConfig)

    def __post_init__(self):
        """Validate the configuration."""
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {self.mode!r}')
        if self.network.inputs != 6 or self.network.outputs != 2:
            raise ValueError('the compensator network has 6 inputs and 2 outputs')
        if not self.period > 0.0:
            raise ValueError(f'period must be > 0 s: {self.period}')


class ReferenceCompensator:
    """Online neural compensation at the desired-trajectory level."""

    def __init__(self, config=CompensatorConfig()):
        """Create the network with seeded initial weights."""
        self.config = config
        self.network = NeuralNetwork(config.network)
        self._kin = TwoLinkArm(config.kinematics)
        self._previous = None  # (eps_dot, E_dot, F_d - F_e) of the last step
        self.phi = (0.0, 0.0)  # (phi_p, phi_f)
        self.training_signal = (0.0, 0.0)
        self.in_contact = False
        self.envelope = CorrectionEnvelope(config.envelope)
        self.guard = DivergenceGuard(config.envelope)
        self.guard.remember(self.network)
        self._paused = 0  # steps left without learning (pause_learning)

    def pause_learning(self, steps):
        """Learn nothing for the next ``steps`` steps; the network keeps compensating.

        For inputs that come back after an outage: the data of the outage shows the sealed
        controller holding its last valid reference, not following this compensator's outputs,
        so eq. (25) would judge outputs that were never used. The finite differences of the
        training signal restart too (the previous step is not the one before).
        """
        if steps < 0:
            raise ValueError(f'steps must be >= 0: {steps}')
        self._paused = max(self._paused, steps)
        self._previous = None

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
        x, y, j11, j12, j21, j22 = self._kin._kinematics(q1, q2)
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
        learn = self._paused == 0
        self._paused = max(0, self._paused - 1)
        if c.mode == 'learn' and learn and self.network._input is not None and not guard.tripped:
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
        t = self.config.training
        prev = self._previous
        use_acc = t.acceleration_terms and prev is not None
        inv_dt = 1.0 / self.config.period
        v_p = (t.position_damping * eps_dot + t.position_stiffness * eps) / t.position_mass
        if use_acc:
            v_p += (eps_dot - prev[0]) * inv_dt
        if not contact:
            v_f = (t.force_damping * big_e_dot + t.free_space_stiffness * big_e
                   + f_d) / t.force_mass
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
        """Write the network weights and shape to a JSON file (warm start)."""
        w1, w2 = self.network.weights()
        n = self.config.network
        with open(path, 'w', encoding='utf-8') as f:
            json.dump({'format': 'nnref-weights-1', 'inputs': n.inputs, 'hidden': n.hidden,
                       'outputs': n.outputs, 'w1': w1, 'w2': w2}, f, indent=1)

    def load_weights(self, path):
        """Load weights saved by ``save_weights``; ValueError on a malformed file."""
        try:
            with open(path, encoding='utf-8') as f:
                data = json.load(f)
            w1, w2 = data['w1'], data['w2']
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f'cannot read weights from {path}: {exc}') from None
        try:
            finite = all(math.isfinite(float(x)) for r in list(w1) + list(w2) for x in r)
        except (ValueError, TypeError) as exc:
            raise ValueError(f'weights in {path} are not nested lists of numbers: {exc}') from None
        if not finite:
            raise ValueError(f'weights in {path} are not finite')
        self.network.set_weights(w1, w2)
        if not self.guard.healthy(self.network.w1, self.network.w2):
            raise ValueError(f'weights in {path} exceed the weight-norm bound '
                             f'{self.config.envelope.max_weight_norm}')
        self.guard.remember(self.network)
