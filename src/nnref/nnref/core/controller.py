"""The sealed Cartesian impedance force-tracking controller (eqs. 4-10).

The controller is 'sealed': its law and its nominal model are fixed by its own configuration.
Its only inputs are the measured joint state, the measured wrench, the reference trajectory
point and the desired wrench. Nothing in here knows about a neural network; compensation can
only reach it by changing the reference it is given.

Force-controlled direction: x (the wall normal). Position-controlled direction: y.
"""

from dataclasses import dataclass

from nnref.core.kernel import kernel
from nnref.core.model import (
    bias_terms,
    inertia_terms,
    jdot_qd,
    kinematics,
    TwoLinkArm,
    TwoLinkParameters,
)
from nnref.core.protective_stop import stop_check, stop_torque
from nnref.core.schema import check, param, section
from nnref.core.signals import reference_tuple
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
        """Build the controller's own model from its configuration (``controller_params``)."""
        self.config = config
        self.params = controller_params(config)
        self.in_contact = False
        self.saturated = False

    def compute(self, q, qd, force, reference, desired_force):
        """Return the joint torques (tau1, tau2) [N·m] for one control step.

        q, qd: measured joint angles/velocities (two each); force: measured (F_x, F_y) [N];
        reference: ``ReferencePoint``; desired_force: F_d along x [N].
        """
        tau1, tau2, self.in_contact, self.saturated = impedance_torque(
            self.params, q[0], q[1], qd[0], qd[1], force[0], force[1],
            reference_tuple(reference), desired_force)
        return tau1, tau2


def controller_params(config):
    """Return the kernel constants of ``impedance_torque``: (arm, law) tuples of floats."""
    g, m = config.gains, config.model
    diagonal = m.inertia if m.kind == 'diagonal' else (1.0, 1.0)
    law = (g.position_stiffness / g.position_mass, g.position_damping / g.position_mass,
           1.0 / g.force_mass, float(g.force_damping), float(g.free_space_stiffness),
           1.0 if m.kind == 'rigid_body' else 0.0, float(m.inertia_scale), float(m.bias_scale),
           m.inertia_scale * diagonal[0], m.inertia_scale * diagonal[1],
           float(config.contact_threshold), float(config.torque_limit[0]),
           float(config.torque_limit[1]))
    return TwoLinkArm(m.rigid_body).kernel_params(), law


@kernel
def impedance_torque(params, q1, q2, qd1, qd2, fx, fy, r, desired_force):
    """Return (tau1, tau2, in_contact, saturated) of the sealed law (class docstring).

    params: ``controller_params``; r: the reference (x, y, vx, vy, ax, ay).
    """
    arm, law = params
    a1, a2, a3, g1, g2, l1, l2 = arm
    kp_over_m, bp_over_m, inv_m, b, k_free = law[0], law[1], law[2], law[3], law[4]
    rigid, inertia_scale, bias_scale, diagonal1, diagonal2 = law[5], law[6], law[7], law[8], law[9]
    threshold, limit1, limit2 = law[10], law[11], law[12]
    rx, ry, rvx, rvy, rax, ray = r
    x, y, j11, j12, j21, j22 = kinematics(l1, l2, q1, q2)
    vx = j11 * qd1 + j12 * qd2
    vy = j21 * qd1 + j22 * qd2
    # Eq. (10), position-controlled direction y.
    v_p = ray + bp_over_m * (rvy - vy) + kp_over_m * (ry - y)
    # Eq. (10), force-controlled direction x.
    in_contact = fx > threshold
    if in_contact:
        v_f = rax + inv_m * (desired_force - fx + b * (rvx - vx))
    else:
        v_f = rax + inv_m * (desired_force + b * (rvx - vx) + k_free * (rx - x))
    # Joint acceleration command qdd = J^-1 (V - Jdot qd) (eq. 3).
    jd1, jd2 = jdot_qd(l1, l2, q1, q2, qd1, qd2)
    e1, e2 = v_f - jd1, v_p - jd2
    det = j11 * j22 - j12 * j21
    qdd1 = (j22 * e1 - j12 * e2) / det
    qdd2 = (j11 * e2 - j21 * e1) / det
    # tau = D-hat qdd + h-hat + J^T F_e (eq. 8 mapped to joint space).
    if rigid != 0.0:
        d11, d12, d22 = inertia_terms(a1, a2, a3, q2)
        h1, h2 = bias_terms(a2, g1, g2, q1, q2, qd1, qd2)
        d11, d12, d22 = inertia_scale * d11, inertia_scale * d12, inertia_scale * d22
        h1, h2 = bias_scale * h1, bias_scale * h2
    else:
        d11, d12, d22, h1, h2 = diagonal1, 0.0, diagonal2, 0.0, 0.0
    tau1 = d11 * qdd1 + d12 * qdd2 + h1 + j11 * fx + j21 * fy
    tau2 = d12 * qdd1 + d22 * qdd2 + h2 + j12 * fx + j22 * fy
    s1, s2 = saturate(tau1, tau2, limit1, limit2)
    return s1, s2, in_contact, s1 != tau1 or s2 != tau2


@kernel
def protected_torque(params, stop, latched, hold_x, hold_y, q1, q2, qd1, qd2, fx, fy, r,
                     desired_force):
    """Return the torque of a step behind the protective stop, and what the stop did.

    (tau1, tau2, in_contact, saturated, latched now, force_ok, |F_e|, speed, hold x, hold y):
    once latched (before or now, ``stop_check``), the saturated hold torque (``stop_torque``)
    replaces the law (``impedance_torque``). params: ``controller_params``; stop:
    ``protective_stop.stop_params``; r: the reference tuple.
    """
    arm, law = params
    x, y, j11, j12, j21, j22 = kinematics(arm[5], arm[6], q1, q2)
    vx = j11 * qd1 + j12 * qd2
    vy = j21 * qd1 + j22 * qd2
    latch_now, force_ok, magnitude, speed = False, True, 0.0, 0.0
    if not latched:
        latch_now, force_ok, magnitude, speed, hx, hy = stop_check(stop, fx, fy, x, y, vx, vy)
        if latch_now:
            latched, hold_x, hold_y = True, hx, hy
    if latched:
        raw1, raw2 = stop_torque(stop, hold_x, hold_y, x, y, vx, vy, j11, j12, j21, j22)
        tau1, tau2 = saturate(raw1, raw2, law[11], law[12])
        in_contact, saturated = fx > law[10], tau1 != raw1 or tau2 != raw2
    else:
        tau1, tau2, in_contact, saturated = impedance_torque(params, q1, q2, qd1, qd2, fx, fy, r,
                                                             desired_force)
    return (tau1, tau2, in_contact, saturated, latch_now, force_ok, magnitude, speed, hold_x,
            hold_y)
