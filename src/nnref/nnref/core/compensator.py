"""Neural reference compensation: the network acts only on the desired trajectory (eqs. 10-25).

The compensator sits in front of the sealed controller. It reads the raw desired trajectory
and the robot's sensors, learns online, and hands the controller a rewritten reference. The
controller's law stays exactly eq. (10) with phi = 0; the rewritten reference makes it compute
what eq. (10) gives with the correction phi = (phi_p, phi_f):

    y reference  y'_d = y_d + phi_p           ->  K_p (eps + phi_p)         (eq. 10, V_p)
    x, contact   x'_e velocity + phi_f        ->  B (E_dot + phi_f)         (eq. 10, V_f)
    x, free      x'_e position + phi_f        ->  K (E + phi_f)             (eq. 10, 'paper')
    x, free      x'_e velocity + phi_f        ->  B (E_dot + phi_f)         ('network', 'pi')

``method`` chooses the law that computes phi (``nnref.core.laws``: the interface in
``laws.base``, nnref's laws and the installed plug-ins in ``laws.registry``): 'network'
(nnref's law), 'paper' (the paper as printed), 'pi' (a classical PI outer loop), ... Every
law goes through the same envelope and divergence guard (``nnref.core.envelope``), and saves
and loads what it learned the same way (``save_state``, ``load_state``).
"""

from dataclasses import make_dataclass
import math

from nnref.core.controller import ControllerConfig, ImpedanceGains
from nnref.core.envelope import CorrectionEnvelope, DivergenceGuard, EnvelopeConfig, window_push
from nnref.core.kernel import kernel
from nnref.core.laws.base import CONTACT, FD, FX, K, Sample, T, VX, VY, X, Y
from nnref.core.laws.registry import LAWS, sections
from nnref.core.model import kinematics, TwoLinkParameters
from nnref.core.schema import check, param, same_as, section
from nnref.core.signals import reference_tuple, ReferencePoint
from nnref.core.state_files import read_state, StateFileError, write_state
from nnref.core.timing import period_param

MODES = ('learn', 'frozen', 'off')
METHODS = tuple(LAWS)
"""Every compensator law of this installation (``nnref.core.laws.registry``)."""


TRIPS = ('output not finite', 'health measure not finite or above its bound (diverged)',
         'correction saturated at the envelope (unstable learning)')
"""Why the divergence guard trips (``fault`` returns an index, or NO_FAULT)."""
NO_FAULT, NOT_FINITE, UNHEALTHY, SATURATED = -1, 0, 1, 2


@kernel
def rewrite(raw, phi_p, phi_f, velocity, in_contact):
    """Return the reference tuple the sealed controller gets from the raw one and phi (eq. 10).

    phi_p [m] shifts the desired y position; phi_f shifts the x reference: its velocity [m/s]
    in contact space, and in free space its position [m] (eq. 10) or, with ``velocity``, its
    velocity too (the law's ``velocity_channel``).
    """
    x, y, vx, vy, ax, ay = raw
    if velocity or in_contact:
        return (x, y + phi_p, vx + phi_f, vy, ax, ay)
    return (x + phi_f, y + phi_p, vx, vy, ax, ay)


def rewrite_reference(raw, phi_p, phi_f, in_contact):
    """Map (raw reference, phi) to the reference the sealed controller gets, as eq. (10).

    phi_p [m] shifts the desired y position; phi_f shifts the x reference: its position [m] in
    free space, its velocity [m/s] in contact space.
    """
    return ReferencePoint(*rewrite(reference_tuple(raw), phi_p, phi_f, False, in_contact))


def rewrite_velocity(raw, phi_p, phi_f):
    """Map (raw reference, phi) to the controller's reference with phi_f always a velocity.

    phi_f [m/s] shifts the velocity of the x reference in free space and in contact alike, so
    it adds B phi_f / M to the controller's acceleration command on both sides of a contact
    switch (beyond the paper; see ``nnref.core.laws.network``).
    """
    return ReferencePoint(*rewrite(reference_tuple(raw), phi_p, phi_f, True, False))


def compensator_params(config):
    """Return (l1, l2, contact_threshold, period, learn mode) of a ``CompensatorConfig``."""
    l1, l2 = config.link_lengths
    return (float(l1), float(l2), float(config.contact_threshold), float(config.period),
            config.mode == 'learn')


@kernel
def measured_sample(p, t, raw, q1, q2, qd1, qd2, fx, desired_force):
    """Return the sample tuple (``laws.base``) of a step: kinematics of the measured joints."""
    x, y, j11, j12, j21, j22 = kinematics(p[0], p[1], q1, q2)
    contact = 1.0 if fx > p[2] else 0.0
    return (t, float(round(t / p[3])), raw[0], raw[1], raw[2], raw[3], raw[4], raw[5], x, y,
            j11 * qd1 + j12 * qd2, j21 * qd1 + j22 * qd2, fx, desired_force, contact)


@kernel
def learning(p, tripped, rearming, rearm_step, steps, paused):
    """Return (rearm now, learn, paused) of a step: a 'relearn' pause ends, the law learns."""
    rearm = tripped and rearming and steps >= rearm_step
    if rearm:
        tripped = False
    return rearm, p[4] and not tripped and paused == 0, max(0, paused - 1)


@kernel
def fault(tripped, finite, healthy):
    """Return NOT_FINITE, UNHEALTHY or NO_FAULT for an untripped guard."""
    if tripped:
        return NO_FAULT
    if not finite:
        return NOT_FINITE
    if not healthy:
        return UNHEALTHY
    return NO_FAULT


def _first_line(cls):
    return (cls.__doc__ or cls.__name__).strip().splitlines()[0].rstrip('.')


def _check_compensator(self):
    """Validate the configuration."""
    check(self)
    if self.network.inputs != 6 or self.network.outputs != 2:
        raise ValueError("the paper's compensator network has 6 inputs and 2 outputs")


_DOC = """Configuration of the reference compensator.

    mode: 'learn' (learn online and compensate), 'frozen' (compensate, no learning), 'off'
        (the raw trajectory passes unchanged).
    method: the law that computes phi (``nnref.core.laws.registry.LAWS``: 'network', nnref's
        law; 'paper', the paper as printed; 'pi', a PI outer loop; and the plug-ins installed).
    one section per law's configuration (``Law.SECTIONS``): network (the network of eqs.
        23-26), learning (nnref's law), scaling (network inputs), training (the paper's
        signals), outer_loop (the PI gains), ...
    gains: the sealed controller's published impedance gains (the training signals' M, B, K).
    contact_threshold: contact space when the measured F_x exceeds it [N]; set it to the
        sealed controller's published threshold.
    link_lengths: used for forward kinematics of the measured joint angles.
    period: the control period [s].
    envelope: bounds of phi and its rate, the law's health bound and divergence fallback.
    """

CompensatorConfig = make_dataclass('CompensatorConfig', [
    ('mode', str, param('learn', 'learn, frozen (no learning) or off (raw trajectory passes)',
                        choices=MODES)),
    ('method', str, param('repetitive', 'the law that computes phi: '
                          + ', '.join(METHODS), choices=METHODS)),
    *[(name, config, section(config, _first_line(config)))
      for name, config in sections().items()],
    ('gains', ImpedanceGains, section(ImpedanceGains, "the controller's published gains")),
    # The sealed controller's published contact rule and the arm's kinematics, declared there.
    ('contact_threshold', float, same_as(ControllerConfig, 'contact_threshold')),
    ('link_lengths', tuple, same_as(TwoLinkParameters, 'link_lengths')),
    ('period', float, period_param()),
    ('envelope', EnvelopeConfig, section(EnvelopeConfig, 'correction envelope (read-only)')),
], frozen=True, namespace={'__post_init__': _check_compensator, '__doc__': _DOC})
CompensatorConfig.__module__ = __name__  # pickled by reference (study workers build it too)


class ReferenceCompensator:
    """Online reference compensation by ``config.method``, inside the envelope and guard."""

    def __init__(self, config=CompensatorConfig()):
        """Create the method's law (seeded initial state)."""
        self.config = config
        self.law = LAWS[config.method](config)
        self.params = compensator_params(config)
        self.phi = (0.0, 0.0)  # (phi_p, phi_f)
        self.in_contact = False
        self.envelope = CorrectionEnvelope(config.envelope)
        self.guard = DivergenceGuard(config.envelope)
        self._rearm_step = None  # step count at which a 'relearn' fallback learns again
        self._steps = 0
        self._ring = [0.0] * config.envelope.saturation_window  # clamped steps, last window
        self._window = [0.0] * 3  # envelope.window_push
        self._paused = 0  # steps left without learning (pause_learning)
        self._last_good = config.envelope.fallback == 'last_good'
        if self._last_good:
            self.guard.remember(self.law)

    @property
    def network(self):
        """The law's network (None for a law without one)."""
        return getattr(self.law, 'network', None)

    @property
    def training_signal(self):
        """The law's training signal of the last step (see the law)."""
        return self.law.training_signal

    def health(self):
        """Return the law's health measure (``Law.health``: a network's weight norm)."""
        return self.law.health()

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

    def sample(self, measurement, raw, desired_force):
        """Return the law's ``Sample`` of one control step (what ``step`` hands the law).

        The measured tool position and velocity by forward kinematics of the joints, and the
        contact decision of the measured force. Changes nothing.
        """
        (q1, q2), (qd1, qd2) = measurement.q, measurement.qd
        s = measured_sample(self.params, measurement.t, reference_tuple(raw), q1, q2, qd1, qd2,
                            measurement.force[0], desired_force)
        return Sample(s[T], int(s[K]), raw, s[X], s[Y], s[VX], s[VY], s[FX], s[FD],
                      s[CONTACT] != 0.0)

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
        sample = self.sample(measurement, raw, desired_force)
        self.in_contact = sample.contact
        guard = self.guard
        rearm, learn, self._paused = learning(self.params, guard.tripped,
                                              self._rearm_step is not None,
                                              self._rearm_step or 0, self._steps, self._paused)
        if rearm:
            guard.rearm()
            self._rearm_step = None
        phi = self.law.step(sample, learn)
        finite = math.isfinite(phi[0]) and math.isfinite(phi[1])
        why = fault(guard.tripped, finite,
                    guard.tripped or not finite or guard.healthy(self.law.health()))
        if why != NO_FAULT:
            self._trip(TRIPS[why])
        elif not guard.tripped and learn and self._last_good:
            guard.remember(self.law)
        if not finite or (guard.tripped and not self._last_good):
            phi = (0.0, 0.0)
        phi_p, phi_f = self.phi = self.envelope.apply(phi)
        if learn and not guard.tripped:
            clamped = 1.0 if self.envelope.saturated else 0.0
            if window_push(self._ring, self._window, clamped) > c.envelope.saturation_limit:
                self._trip(TRIPS[SATURATED])
        return ReferencePoint(*rewrite(reference_tuple(raw), phi_p, phi_f,
                                       self.law.velocity_channel, sample.contact))

    def _trip(self, reason):
        """Trip the guard and fall back as ``envelope.fallback`` says."""
        env = self.config.envelope
        self.guard.trip(self.law, reason)
        self._window[:] = [0.0] * 3  # the saturation window starts empty
        if env.fallback == 'relearn' and self.guard.trip_count <= env.max_relearns:
            self.law.reset(env.relearn_scale ** self.guard.trip_count)
            self._rearm_step = self._steps + max(1, int(round(env.relearn_delay
                                                              / self.config.period)))

    def save_state(self, path):
        """Write what the law learned (``Law.state``) to a JSON file atomically (warm start).

        Raises OSError (a full disk, ...) with an existing file left unchanged; see
        ``nnref.core.state_files.write_state``.
        """
        write_state(path, self.law.state())

    def load_state(self, path):
        """Load a state saved by ``save_state``; StateFileError (one line) on a bad file.

        The file is read strictly (``nnref.core.state_files.read_state``), the law validates
        its content (``Law.load_state``), and its health must be within the envelope's bound
        (``max_health``); on any problem the current state stays.
        """
        data = read_state(path)
        before = self.law.state()
        try:
            self.law.load_state(data)
        except ValueError as exc:
            raise StateFileError(f'law state in {path}: {exc}') from None
        if not self.guard.healthy(self.law.health()):
            self.law.load_state(before)
            raise StateFileError(f'law state in {path} exceeds the health bound '
                                 f'{self.config.envelope.max_health} (a network: its weight '
                                 'norm)')
        if self._last_good:
            self.guard.remember(self.law)
