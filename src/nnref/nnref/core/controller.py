"""The sealed Cartesian impedance force-tracking controller (eqs. 4-10).

The controller is 'sealed': its law and its nominal model are fixed by its own configuration.
Its only inputs are the measured joint state, the measured wrench, the reference trajectory
point and the desired wrench. Nothing in here knows about a neural network; compensation can
only reach it by changing the reference it is given.

Force-controlled direction: x (the wall normal). Position-controlled direction: y.
"""

from dataclasses import dataclass

from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.schema import check, param, section
from nnref.core.supervisor import SafetyConfig, saturate

NOMINAL_MODEL_KINDS = ('rigid_body', 'diagonal', 'identity')


@dataclass(frozen=True)
class ImpedanceGains:
    """Impedance parameters of eq. (10), paper Sec. V-B defaults.

    Position direction (y): M = position_mass, B = position_damping (k_d = 20),
    K = position_stiffness (k_p = 100).
    Force direction (x): M = force_mass (m = 1), B = force_damping (b = 100); K = 0 in contact
    (eq. 6); in free space K = free_space_stiffness, which the paper does not give: the default
    2500 N/m/kg makes the free-space approach critically damped, b^2 = 4 m k.

    These are the sealed controller's published gains: the controller runs with them, and the
    compensator's training signal (eqs. 18-21) is written with the same values.
    """

    position_mass: float = param(1.0, 'M of eq. (10) in y', low=0.0, open_low=True, high=1e9)
    position_damping: float = param(20.0, 'B of eq. (10) in y (k_d)', low=0.0, high=1e9)
    position_stiffness: float = param(100.0, 'K of eq. (10) in y (k_p)', low=0.0, high=1e9)
    force_mass: float = param(1.0, 'm of eq. (10) in x', low=0.0, open_low=True, high=1e9)
    force_damping: float = param(100.0, 'b of eq. (10) in x', low=0.0, high=1e9)
    free_space_stiffness: float = param(2500.0, 'k of eq. (10) in x, free space', low=0.0,
                                        high=1e9)

    def __post_init__(self):
        """Validate the gains."""
        check(self)


@dataclass(frozen=True)
class NominalModel:
    """The controller's own robot model D-hat, h-hat (never the plant object itself).

    kind 'rigid_body': D-hat(q) = inertia_scale * D(q), h-hat(q, qd) = bias_scale * h(q, qd)
        of a two-link arm with the data ``rigid_body`` (exact when it equals the plant's data and
        both scales are 1; scaled masses scale D and h alike, the two scales separate them;
        bias_scale = 0 is 'no Coriolis/gravity model').
    kind 'diagonal': the 'robot dynamics unknown' guess: constant
        D-hat = inertia_scale * diag(inertia), h-hat = 0.
    kind 'identity': D-hat = inertia_scale * I, h-hat = 0 (no model at all).
    Kinematics (forward kinematics, J, Jdot) always use ``rigid_body.link_lengths``: a sealed
    industrial controller knows its kinematics even when it does not know its dynamics.
    """

    kind: str = param('rigid_body', 'nominal model family of D-hat, h-hat',
                      choices=NOMINAL_MODEL_KINDS)
    rigid_body: TwoLinkParameters = section(TwoLinkParameters, 'nominal model data')
    inertia: tuple = param((1.0, 0.3), "constant diagonal D-hat of kind 'diagonal'",
                           unit='kg m^2', low=0.0, open_low=True, high=1e9)
    inertia_scale: float = param(1.0, 'factor on D-hat (every kind)', low=0.0, open_low=True,
                                 high=1e3)
    bias_scale: float = param(1.0, "factor on h-hat of kind 'rigid_body' (0: h-hat = 0)",
                              low=0.0, high=1e3)

    def __post_init__(self):
        """Validate the model choice."""
        check(self)


@dataclass(frozen=True)
class ControllerConfig:
    """Configuration of the sealed controller.

    contact_threshold: the controller is in contact space when the measured normal force
        F_x exceeds this value [N], in free space otherwise (decided every step from the
        force sensor alone; no hysteresis, no state).
    torque_limit: per-joint saturation of the commanded torque [N·m].
    safety: reference watchdog and validation, protective stop and target limit, applied
        around the law by ``nnref.core.supervisor.ControllerSupervisor``.
    """

    gains: ImpedanceGains = section(ImpedanceGains, 'impedance gains of eq. (10)')
    model: NominalModel = section(NominalModel, "the controller's own model")
    contact_threshold: float = param(0.5, 'contact space when the measured F_x exceeds it',
                                     unit='N', low=0.0, high=1e9)
    torque_limit: tuple = param((200.0, 200.0), 'per-joint torque saturation', unit='N m',
                                low=0.0, open_low=True, high=1e9)
    safety: SafetyConfig = section(SafetyConfig, 'safety limits (read-only)')

    def __post_init__(self):
        """Validate the configuration."""
        check(self)


class ImpedanceController:
    """F = D-hat* V + h-hat* + F_e (eq. 8), V = [V_p, V_f] of eq. (10), tau = J^T F.

    With D-hat* = J^-T D-hat J^-1 and h-hat* = J^-T h-hat - D-hat* Jdot J^-1 Xdot (eq. 4; the
    paper prints J^T D J^-1, a typo: only J^-T makes D* the Cartesian inertia of eq. 4), the
    joint torque is computed without forming D-hat*:

        tau = J^T F = D-hat J^-1 (V - Jdot qd) + h-hat + J^T F_e.

    Eq. (10), with eps = X_d - X in y and E = X'_e - X in x:
        V_p = ydd_d + (B_p eps_dot + K_p eps) / M_p
        V_f = xdd'_e + (F_d + b E_dot + k E) / m        free space
        V_f = xdd'_e + (F_d - F_e + b E_dot) / m        contact space
    The network terms phi_p, phi_f of eq. (10) are *not* here: they arrive through the
    reference (see ``nnref.core.compensator.rewrite_reference``).
    """

    def __init__(self, config=ControllerConfig()):
        """Build the controller's own model from its configuration."""
        self.config = config
        self._model = TwoLinkArm(config.model.rigid_body)
        g = config.gains
        self._kp_over_m = g.position_stiffness / g.position_mass
        self._bp_over_m = g.position_damping / g.position_mass
        self._inv_m = 1.0 / g.force_mass
        self._b = g.force_damping
        self._k_free = g.free_space_stiffness
        m = config.model
        self._rigid = m.kind == 'rigid_body'
        self._inertia_scale, self._bias_scale = m.inertia_scale, m.bias_scale
        diagonal = m.inertia if m.kind == 'diagonal' else (1.0, 1.0)
        self._diagonal = (m.inertia_scale * diagonal[0], m.inertia_scale * diagonal[1])
        self.in_contact = False
        self.saturated = False

    def compute(self, q, qd, force, reference, desired_force):
        """Return the joint torques (tau1, tau2) [N·m] for one control step.

        q, qd: measured joint angles/velocities (two each); force: measured (F_x, F_y) [N];
        reference: ``ReferencePoint``; desired_force: F_d along x [N].
        """
        q1, q2 = q
        qd1, qd2 = qd
        fx, fy = force
        model = self._model
        x, y, j11, j12, j21, j22 = model.kinematics(q1, q2)
        vx = j11 * qd1 + j12 * qd2
        vy = j21 * qd1 + j22 * qd2
        r = reference
        # Eq. (10), position-controlled direction y.
        v_p = r.ay + self._bp_over_m * (r.vy - vy) + self._kp_over_m * (r.y - y)
        # Eq. (10), force-controlled direction x.
        self.in_contact = fx > self.config.contact_threshold
        if self.in_contact:
            v_f = r.ax + self._inv_m * (desired_force - fx + self._b * (r.vx - vx))
        else:
            v_f = r.ax + self._inv_m * (desired_force + self._b * (r.vx - vx)
                                        + self._k_free * (r.x - x))
        # Joint acceleration command qdd = J^-1 (V - Jdot qd) (eq. 3).
        jd1, jd2 = model.jdot_qd(q1, q2, qd1, qd2)
        a1, a2 = v_f - jd1, v_p - jd2
        det = j11 * j22 - j12 * j21
        qdd1 = (j22 * a1 - j12 * a2) / det
        qdd2 = (j11 * a2 - j21 * a1) / det
        # tau = D-hat qdd + h-hat + J^T F_e (eq. 8 mapped to joint space).
        if self._rigid:
            d11, d12, d22 = model.inertia_terms(q2)
            h1, h2 = model.bias_terms(q1, q2, qd1, qd2)
            s, b = self._inertia_scale, self._bias_scale
            d11, d12, d22, h1, h2 = s * d11, s * d12, s * d22, b * h1, b * h2
        else:
            (d11, d22), d12, h1, h2 = self._diagonal, 0.0, 0.0, 0.0
        tau1 = d11 * qdd1 + d12 * qdd2 + h1 + j11 * fx + j21 * fy
        tau2 = d12 * qdd1 + d22 * qdd2 + h2 + j12 * fx + j22 * fy
        tau = saturate((tau1, tau2), self.config.torque_limit)
        self.saturated = tau != (tau1, tau2)
        return tau
