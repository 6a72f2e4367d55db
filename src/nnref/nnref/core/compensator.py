"""Neural reference compensation: the network acts only on the desired trajectory (eqs. 10-25).

The compensator sits in front of the sealed controller. It reads the raw desired trajectory
and the robot's sensors, learns online, and hands the controller a rewritten reference. The
controller's law stays exactly eq. (10) with phi = 0; the rewritten reference makes it compute
what eq. (10) gives with the correction phi = (phi_p, phi_f):

    y reference  y'_d = y_d + phi_p           ->  K_p (eps + phi_p)         (eq. 10, V_p)
    x, contact   x'_e velocity + phi_f        ->  B (E_dot + phi_f)         (eq. 10, V_f)
    x, free      x'_e position + phi_f        ->  K (E + phi_f)             (eq. 10, 'paper')
    x, free      x'_e velocity + phi_f        ->  B (E_dot + phi_f)         ('network', 'pi')

``method`` chooses who computes phi: 'network' (nnref's law, ``nnref.core.learning``),
'paper' (the paper as printed) or 'pi' (a classical PI outer loop, ``nnref.core.outer_loop``).
Every method goes through the same envelope and divergence guard (``nnref.core.envelope``).
"""

from collections import deque
from dataclasses import dataclass, replace
import math

from nnref.core.controller import ImpedanceGains
from nnref.core.envelope import (
    CorrectionEnvelope,
    DivergenceGuard,
    EnvelopeConfig,
    weight_norm,
)
from nnref.core.learning import NnrefLaw, PaperLaw, Sample
from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.network import NetworkConfig
from nnref.core.outer_loop import OuterLoop, OuterLoopConfig
from nnref.core.schema import check, param, section
from nnref.core.signals import ReferencePoint
from nnref.core.timing import period_param
from nnref.core.weights import read_weights, write_weights

MODES = ('learn', 'frozen', 'off')
METHODS = ('network', 'paper', 'pi')
CONTACT_SIGNALS = ('force_error', 'force_rate')
LAWS = {'network': NnrefLaw, 'paper': PaperLaw, 'pi': OuterLoop}


def rewrite_reference(raw, phi_p, phi_f, in_contact):
    """Map (raw reference, phi) to the reference the sealed controller gets, as eq. (10).

    phi_p [m] shifts the desired y position; phi_f shifts the x reference: its position [m] in
    free space, its velocity [m/s] in contact space.
    """
    if in_contact:
        return replace(raw, y=raw.y + phi_p, vx=raw.vx + phi_f)
    return replace(raw, y=raw.y + phi_p, x=raw.x + phi_f)


def rewrite_velocity(raw, phi_p, phi_f):
    """Map (raw reference, phi) to the controller's reference with phi_f always a velocity.

    phi_f [m/s] shifts the velocity of the x reference in free space and in contact alike, so
    it adds B phi_f / M to the controller's acceleration command on both sides of a contact
    switch (beyond the paper; see ``nnref.core.learning``).
    """
    return ReferencePoint(raw.x, raw.y + phi_p, raw.vx + phi_f, raw.vy, raw.ax, raw.ay)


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


@dataclass(frozen=True)
class LearningConfig:
    """Constants of nnref's law (method 'network'; ``nnref.core.learning``).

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


@dataclass(frozen=True)
class CompensatorConfig:
    """Configuration of the reference compensator.

    mode: 'learn' (learn online and compensate), 'frozen' (compensate, no learning), 'off'
        (the raw trajectory passes unchanged).
    method: 'network' (nnref's law), 'paper' (the paper as printed), 'pi' (PI outer loop).
    network: the paper's network constants (method 'paper'; 'network' takes its size and seed).
    gains: the sealed controller's published impedance gains (the training signals' M, B, K).
    training: the paper's training signals; learning: nnref's law; outer_loop: the PI gains.
    contact_threshold: contact space when the measured F_x exceeds it [N]; set it to the
        sealed controller's published threshold.
    link_lengths: used for forward kinematics of the measured joint angles.
    envelope: bounds of phi and its rate, weight-norm bound and divergence fallback.
    """

    mode: str = param('learn', 'learn, frozen (no learning) or off (raw trajectory passes)',
                      choices=MODES)
    method: str = param('network', "who computes phi: network (nnref's law), paper (as "
                        'printed) or pi (outer loop)', choices=METHODS)
    network: NetworkConfig = section(NetworkConfig, 'the network of eqs. (23)-(26)')
    gains: ImpedanceGains = section(ImpedanceGains, "the controller's published gains")
    training: TrainingSignalConfig = section(TrainingSignalConfig, "the paper's signals")
    learning: LearningConfig = section(LearningConfig, "nnref's law")
    outer_loop: OuterLoopConfig = section(OuterLoopConfig, 'the PI outer loop')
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
            raise ValueError("the paper's compensator network has 6 inputs and 2 outputs")


class ReferenceCompensator:
    """Online reference compensation by ``config.method``, inside the envelope and guard."""

    def __init__(self, config=CompensatorConfig()):
        """Create the method's law (seeded initial weights)."""
        self.config = config
        self.law = LAWS[config.method](config)
        self._kin = TwoLinkArm(TwoLinkParameters(link_lengths=config.link_lengths))
        self.phi = (0.0, 0.0)  # (phi_p, phi_f)
        self.in_contact = False
        self.envelope = CorrectionEnvelope(config.envelope)
        self.guard = DivergenceGuard(config.envelope)
        self._rearm_step = None  # step count at which a 'relearn' fallback learns again
        self._steps = 0
        self._saturated = deque(maxlen=config.envelope.saturation_window)
        self._paused = 0  # steps left without learning (pause_learning)
        if self.network is not None:
            self.guard.remember(self.network)

    @property
    def network(self):
        """The law's network (None for the PI outer loop)."""
        return self.law.network

    @property
    def training_signal(self):
        """The law's training signal of the last step (see the law)."""
        return self.law.training_signal

    def weight_norm(self):
        """Return the Frobenius norm of the network's weights (0 without a network)."""
        net = self.network
        return 0.0 if net is None else net.norm()

    def pause_learning(self, steps):
        """Learn nothing for the next ``steps`` steps; the law keeps compensating.

        For inputs that come back after an outage: the data of the outage shows the sealed
        controller holding its last valid reference, not following this compensator's outputs,
        so learning would judge outputs that were never used. The first step that learns again
        learns from a step inside the pause (a reference that was used), never from one before.
        """
        if steps < 0:
            raise ValueError(f'steps must be >= 0: {steps}')
        self._paused = max(self._paused, steps)

    def step(self, measurement, raw, desired_force):
        """Return the rewritten reference for one control step and learn.

        measurement: ``Measurement`` of this step; raw: the raw desired ``ReferencePoint`` of
        this step; desired_force: F_d [N]. The law learns from what its previous output did
        (the residual or training signal of this step), then computes this step's phi.
        """
        c = self.config
        if c.mode == 'off':
            return raw
        self._steps += 1
        q1, q2 = measurement.q
        qd1, qd2 = measurement.qd
        fx = measurement.force[0]
        x, y, j11, j12, j21, j22 = self._kin.kinematics(q1, q2)
        sample = Sample(raw, x, y, j11 * qd1 + j12 * qd2, j21 * qd1 + j22 * qd2, fx,
                        desired_force, fx > c.contact_threshold)
        self.in_contact = sample.contact
        guard = self.guard
        if guard.tripped and self._rearm_step is not None and self._steps >= self._rearm_step:
            guard.rearm()
            self._rearm_step = None
        learn = c.mode == 'learn' and not guard.tripped and self._paused == 0
        self._paused = max(0, self._paused - 1)
        phi = self.law.step(sample, learn)
        if not guard.tripped:
            net = self.network
            if not (math.isfinite(phi[0]) and math.isfinite(phi[1])):
                self._trip('output not finite')
            elif net is not None and not guard.healthy(net.norm()):
                self._trip('weights not finite or above the norm bound')
            elif net is not None and learn and c.envelope.fallback == 'last_good':
                guard.remember(net)
        if guard.tripped and c.envelope.fallback != 'last_good':
            phi = (0.0, 0.0)
        elif not (math.isfinite(phi[0]) and math.isfinite(phi[1])):
            phi = (0.0, 0.0)
        phi_p, phi_f = self.phi = self.envelope.apply(phi)
        if learn and not guard.tripped:
            saturated = self._saturated
            saturated.append(self.envelope.saturated)
            if sum(saturated) > c.envelope.saturation_limit:
                self._trip('correction saturated at the envelope (unstable learning)')
        if self.law.velocity_channel:
            return rewrite_velocity(raw, phi_p, phi_f)
        return rewrite_reference(raw, phi_p, phi_f, sample.contact)

    def _trip(self, reason):
        """Trip the guard and fall back as ``envelope.fallback`` says."""
        env = self.config.envelope
        self.guard.trip(self.network, reason)
        self._saturated.clear()
        if env.fallback == 'relearn' and self.guard.trip_count <= env.max_relearns:
            self.law.reset(env.relearn_scale ** self.guard.trip_count)
            self._rearm_step = self._steps + max(1, int(round(env.relearn_delay
                                                              / self.config.period)))

    def save_weights(self, path):
        """Write the network weights and shape to a JSON file atomically (warm start).

        Raises OSError (a full disk, ...) with an existing file left unchanged; see
        ``nnref.core.weights.write_weights``.
        """
        if self.network is None:
            raise ValueError(f'method {self.config.method!r} has no network weights to save')
        write_weights(path, self.network.config, *self.network.weights())

    def load_weights(self, path):
        """Load weights saved by ``save_weights``; ValueError (one line) on a bad file.

        The file is read strictly (``nnref.core.weights.read_weights``: size, numbers, shape)
        and its weights must be within the envelope's weight-norm bound; on any problem the
        current weights stay.
        """
        if self.network is None:
            raise ValueError(f'method {self.config.method!r} has no network weights to load')
        w1, w2 = read_weights(path, self.network.config)
        # weight_norm is what network.norm() computes (its compiled twin is bit for bit equal).
        if not self.guard.healthy(weight_norm(w1, w2)):
            raise ValueError(f'weights in {path} exceed the weight-norm bound '
                             f'{self.config.envelope.max_weight_norm}')
        self.network.set_weights(w1, w2)
        self.guard.remember(self.network)
