"""Protective stop of the sealed controller on excessive contact force (ROS-free).

When the measured contact force |F_e| exceeds ``force_limit`` (default 100 N, well below the
140 N quasi-static range that ISO/TS 15066 gives for the hands), or the measured tool speed
exceeds ``speed_limit`` (default 1 m/s; a normal run stays below 0.3 m/s), the stop latches and
the
controller leaves its force-tracking law for a compliant Cartesian position hold with zero force
demand:

    X_hold = X_latch - retreat * F_e / |F_e|        (a small step back, away from the contact)
    tau    = J(q)^T (K_h (X_hold - X) - B_h Xdot)

The hold needs no dynamic model (it is a passive spring-damper about a fixed point, stable for
any inertia), so it behaves the same with the exact and with the unknown model. The soft spring
K_h lets the environment push the tool back instead of clamping it where the force peaked; the
retreat lifts the tool off a stiff contact. The stop stays latched until the controller is
restarted (a protective stop needs an operator); the torque is still saturated per joint.
"""

from dataclasses import dataclass
import math

from nnref.core.schema import check, param


@dataclass(frozen=True)
class ProtectiveStopConfig:
    """Limit and hold gains of the protective stop.

    force_limit: |F_e| [N] above which the stop latches.
    speed_limit: measured tool speed [m/s] above which the stop latches.
    hold_stiffness: K_h [N/m] of the Cartesian hold; hold_damping: B_h [N s/m].
    retreat: distance [m] the hold point is moved back against the measured force.
    """

    force_limit: float = param(100.0, 'protective stop when |F_e| exceeds it', unit='N',
                               low=1e-3, high=1000.0)
    speed_limit: float = param(1.0, 'protective stop when the tool speed exceeds it',
                               unit='m/s', low=1e-6, high=100.0)
    hold_stiffness: float = param(1000.0, 'Cartesian hold stiffness after a protective stop',
                                  unit='N/m', low=0.0, high=1e9)
    hold_damping: float = param(100.0, 'Cartesian hold damping after a protective stop',
                                unit='N s/m', low=0.0, high=1e9)
    retreat: float = param(0.01, 'hold point set back against the force', unit='m', low=0.0,
                           high=0.1)

    def __post_init__(self):
        """Validate the limit and the gains."""
        check(self)


class ProtectiveStop:
    """Latches on excessive force and then computes the hold torque."""

    def __init__(self, config=ProtectiveStopConfig()):
        """Start unlatched."""
        self.config = config
        self.latched = False
        self.latch_step = None
        self.latch_force = 0.0
        self.hold = None
        self.reason = ''

    def check(self, k, force, tool, velocity=(0.0, 0.0)):
        """Latch if |force| or the tool speed exceed their limits at step k.

        Return True on the latching step. A non-finite reading latches too: the controller
        cannot regulate what it cannot measure.
        """
        if self.latched:
            return False
        fx, fy = force
        magnitude = math.hypot(fx, fy)
        speed = math.hypot(*velocity)
        force_ok = math.isfinite(magnitude) and magnitude <= self.config.force_limit
        speed_ok = math.isfinite(speed) and speed <= self.config.speed_limit
        if force_ok and speed_ok:
            return False
        self.latched, self.latch_step, self.latch_force = True, k, magnitude
        self.reason = (f'|F_e| = {magnitude:.1f} N > {self.config.force_limit} N'
                       if not force_ok else
                       f'tool speed {speed:.2f} m/s > {self.config.speed_limit} m/s')
        x, y = tool
        if math.isfinite(magnitude) and magnitude > 0.0:
            r = self.config.retreat / magnitude
            self.hold = (x - r * fx, y - r * fy)
        else:
            self.hold = (x, y)
        return True

    def torque(self, tool, velocity, jacobian):
        """Return the hold torque J^T (K_h (X_hold - X) - B_h Xdot) (two scalars)."""
        c = self.config
        (x, y), (vx, vy) = tool, velocity
        j11, j12, j21, j22 = jacobian
        fx = c.hold_stiffness * (self.hold[0] - x) - c.hold_damping * vx
        fy = c.hold_stiffness * (self.hold[1] - y) - c.hold_damping * vy
        return j11 * fx + j21 * fy, j12 * fx + j22 * fy
