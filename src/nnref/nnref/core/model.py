"""Rigid-body model of the planar two-link arm (paper eqs. 1-3).

Joint angles are measured from the base x axis (q1) and relative to link 1 (q2). The arm moves
in the horizontal x-y plane by default (no gravity); gravity along -y is optional. All
quantities are SI: rad, rad/s, m, kg, N, N·m.

The model data (``TwoLinkParameters``) is constant; the per-step state (q, qd) is passed in,
as in Pinocchio's model/data split. Every textbook function returns numpy arrays; the hot
simulation path calls the scalar kernels that the textbook
functions are built on (``inertia_terms``, ``bias_terms``, ``kinematics``, ``jdot_qd``: the
public scalar kernels that the plant, the controller and the compensator call), so each formula
is written exactly once.
"""

from dataclasses import dataclass
import math

import numpy as np

from nnref.core.kernel import kernel
from nnref.core.schema import check, param

MASS_MODELS = ('rod', 'point')


@dataclass(frozen=True)
class TwoLinkParameters:
    """Constant model data of the two-link arm.

    Attributes
    ----------
    link_lengths: (l1, l2) [m], paper: 0.4 m each.
    link_masses: (m1, m2) [kg], paper: 5 kg each.
    mass_model: 'rod' (uniform slender rods, centre of mass at mid-link, I = m l^2 / 12 about
        the centre of mass) or 'point' (point masses at the link ends, I = 0).
    gravity: magnitude of gravity along -y [m/s^2]; 0.0 for the horizontal plane (default).

    """

    link_lengths: tuple = param((0.4, 0.4), 'link lengths', unit='m', low=1e-3, high=10.0)
    link_masses: tuple = param((5.0, 5.0), 'link masses', unit='kg', low=0.0, open_low=True,
                               high=1e4)
    mass_model: str = param('rod', 'mass distribution of the links', choices=MASS_MODELS)
    gravity: float = param(0.0, 'gravity along -y (0: horizontal plane)', unit='m/s^2', low=0.0,
                           high=100.0)

    def __post_init__(self):
        """Validate the model data."""
        check(self)

    @property
    def com_distances(self):
        """Distances (lc1, lc2) from each joint to its link's centre of mass [m]."""
        l1, l2 = self.link_lengths
        return (0.5 * l1, 0.5 * l2) if self.mass_model == 'rod' else (l1, l2)

    @property
    def com_inertias(self):
        """Rotational inertias (I1, I2) of the links about their centres of mass [kg m^2]."""
        if self.mass_model == 'point':
            return (0.0, 0.0)
        (l1, l2), (m1, m2) = self.link_lengths, self.link_masses
        return (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0)


class TwoLinkArm:
    """Kinematics and dynamics D(q) qdd + C(q, qd) qd + G(q) = tau - tau_e (eq. 1)."""

    def __init__(self, params=TwoLinkParameters()):
        """Precompute the constant inertial groupings of ``params``."""
        self.params = params
        (m1, m2), (l1, l2) = params.link_masses, params.link_lengths
        (lc1, lc2), (i1, i2) = params.com_distances, params.com_inertias
        self.l1, self.l2 = l1, l2
        # The inertial groupings: D11 = a1 + 2 a2 cos q2, D12 = a3 + a2 cos q2, D22 = a3;
        # gravity torques G1 = g1 cos q1 + g2 cos(q1 + q2), G2 = g2 cos(q1 + q2).
        self.a1 = i1 + m1 * lc1 * lc1 + i2 + m2 * (l1 * l1 + lc2 * lc2)
        self.a2 = m2 * l1 * lc2
        self.a3 = i2 + m2 * lc2 * lc2
        self.g1 = (m1 * lc1 + m2 * l1) * params.gravity
        self.g2 = m2 * lc2 * params.gravity

    # --- scalar kernels (hot path) -------------------------------------------------------

    def kernel_params(self):
        """Return (a1, a2, a3, g1, g2, l1, l2): the constants the kernels below take."""
        return (self.a1, self.a2, self.a3, self.g1, self.g2, self.l1, self.l2)

    def inertia_terms(self, q2):
        """Return (D11, D12, D22) of the symmetric mass matrix at elbow angle q2."""
        return inertia_terms(self.a1, self.a2, self.a3, q2)

    def bias_terms(self, q1, q2, qd1, qd2):
        """Return h = C(q, qd) qd + G(q) (eq. 2) as two scalars."""
        return bias_terms(self.a2, self.g1, self.g2, q1, q2, qd1, qd2)

    def kinematics(self, q1, q2):
        """Return (x, y, J11, J12, J21, J22) of the tool point."""
        return kinematics(self.l1, self.l2, q1, q2)

    def jdot_qd(self, q1, q2, qd1, qd2):
        """Return the product Jdot(q, qd) qd (the velocity term of eq. 3) as two scalars."""
        return jdot_qd(self.l1, self.l2, q1, q2, qd1, qd2)

    # --- textbook API --------------------------------------------------------------------

    def mass_matrix(self, q):
        """Return the 2x2 inertia matrix D(q) of eq. (1) [kg m^2]."""
        d11, d12, d22 = self.inertia_terms(q[1])
        return np.array([[d11, d12], [d12, d22]])

    def coriolis(self, q, qd):
        """Return the Coriolis/centrifugal torque vector C(q, qd) qd of eq. (1), shape (2,)."""
        a2s = self.a2 * math.sin(q[1])
        return np.array([-a2s * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]), a2s * qd[0] * qd[0]])

    def gravity(self, q):
        """Return the gravity torque vector G(q) of eq. (1) [N·m], shape (2,)."""
        c12 = math.cos(q[0] + q[1])
        return np.array([self.g1 * math.cos(q[0]) + self.g2 * c12, self.g2 * c12])

    def bias(self, q, qd):
        """Return h = C(q, qd) qd + G(q) of eq. (2), shape (2,)."""
        return np.array(self.bias_terms(q[0], q[1], qd[0], qd[1]))

    def forward_kinematics(self, q):
        """Return the tool position X = [x, y] [m] in the base frame, shape (2,)."""
        return np.array(self.kinematics(q[0], q[1])[:2])

    def jacobian(self, q):
        """Return the 2x2 Jacobian J(q) with Xdot = J qd."""
        _, _, j11, j12, j21, j22 = self.kinematics(q[0], q[1])
        return np.array([[j11, j12], [j21, j22]])

    def jacobian_dot(self, q, qd):
        """Return the time derivative Jdot(q, qd) of the Jacobian, used in eq. (3)."""
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        w12 = qd[0] + qd[1]
        l1, l2 = self.l1, self.l2
        return np.array([[-l1 * c1 * qd[0] - l2 * c12 * w12, -l2 * c12 * w12],
                         [-l1 * s1 * qd[0] - l2 * s12 * w12, -l2 * s12 * w12]])

    def kinetic_energy(self, q, qd):
        """Return T = qd^T D(q) qd / 2 [J]."""
        d11, d12, d22 = self.inertia_terms(q[1])
        return 0.5 * (d11 * qd[0] * qd[0] + 2.0 * d12 * qd[0] * qd[1] + d22 * qd[1] * qd[1])

    def potential_energy(self, q):
        """Return the gravitational potential energy relative to y = 0 [J]."""
        return self.g1 * math.sin(q[0]) + self.g2 * math.sin(q[0] + q[1])

    def inverse_kinematics(self, x, y, elbow=1.0):
        """Return joint angles (q1, q2) that place the tool at (x, y).

        ``elbow`` > 0 selects q2 > 0 (elbow on the right-hand side when looking along x).
        Raises ValueError outside the reachable annulus.
        """
        l1, l2 = self.l1, self.l2
        c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        if not -1.0 <= c2 <= 1.0:
            raise ValueError(f'tool position ({x}, {y}) is outside the reachable workspace')
        q2 = math.copysign(math.acos(c2), elbow)
        q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        return q1, q2


@kernel
def inertia_terms(a1, a2, a3, q2):
    """Return (D11, D12, D22) of eq. (1) from the inertial groupings (``TwoLinkArm``)."""
    a2c = a2 * math.cos(q2)
    return a1 + 2.0 * a2c, a3 + a2c, a3


@kernel
def bias_terms(a2, g1, g2, q1, q2, qd1, qd2):
    """Return h = C(q, qd) qd + G(q) of eq. (2) as two scalars."""
    a2s = a2 * math.sin(q2)
    c12 = math.cos(q1 + q2)
    h1 = -a2s * (2.0 * qd1 * qd2 + qd2 * qd2) + g1 * math.cos(q1) + g2 * c12
    h2 = a2s * qd1 * qd1 + g2 * c12
    return h1, h2


@kernel
def kinematics(l1, l2, q1, q2):
    """Return (x, y, J11, J12, J21, J22) of the tool point of links l1, l2."""
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    return (l1 * c1 + l2 * c12, l1 * s1 + l2 * s12,
            -l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)


@kernel
def jdot_qd(l1, l2, q1, q2, qd1, qd2):
    """Return Jdot(q, qd) qd (the velocity term of eq. 3) as two scalars."""
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    w12 = qd1 + qd2
    return (-l1 * c1 * qd1 * qd1 - l2 * c12 * w12 * w12,
            -l1 * s1 * qd1 * qd1 - l2 * s12 * w12 * w12)
