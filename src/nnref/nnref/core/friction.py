"""Joint friction of the real robot (one of the paper's 'robot dynamic uncertainties')."""

from dataclasses import dataclass
import math

from nnref.core.kernel import kernel
from nnref.core.schema import check, param


@dataclass(frozen=True)
class JointFriction:
    """Viscous plus smoothed Coulomb friction per joint.

    tau_f,i = viscous_i * qd_i + coulomb_i * tanh(qd_i / velocity_scale)   [N·m]

    The tanh keeps the right-hand side smooth so that the RK4 integrator keeps its order; it
    reaches 76 % of the Coulomb level at qd = velocity_scale.

    Attributes
    ----------
    viscous: (b1, b2) [N·m·s/rad].
    coulomb: (c1, c2) [N·m].
    velocity_scale: smoothing velocity of the Coulomb term [rad/s].

    """

    viscous: tuple = param((0.0, 0.0), 'viscous joint friction per joint', unit='N m s/rad',
                           low=0.0, high=1e9)
    coulomb: tuple = param((0.0, 0.0), 'Coulomb joint friction per joint', unit='N m', low=0.0,
                           high=1e9)
    velocity_scale: float = param(0.01, 'Coulomb smoothing velocity', unit='rad/s', low=0.0,
                                  open_low=True, high=1e9)

    def __post_init__(self):
        """Validate the friction coefficients."""
        check(self)

    def torque(self, qd1, qd2):
        """Return the friction torques (tau_f1, tau_f2) opposing the joint velocities."""
        (b1, b2), (c1, c2), s = self.viscous, self.coulomb, self.velocity_scale
        return friction_torque(b1, c1, s, qd1), friction_torque(b2, c2, s, qd2)

    def kernel_params(self):
        """Return (b1, b2, c1, c2, velocity_scale) for ``friction_torque``."""
        (b1, b2), (c1, c2) = self.viscous, self.coulomb
        return (float(b1), float(b2), float(c1), float(c2), float(self.velocity_scale))


@kernel
def friction_torque(viscous, coulomb, velocity_scale, qd):
    """Return the friction torque of one joint at velocity qd: the law, written once."""
    return viscous * qd + coulomb * math.tanh(qd / velocity_scale)
