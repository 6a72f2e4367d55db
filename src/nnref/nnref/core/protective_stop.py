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

from nnref.core.kernel import kernel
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
    """Latches on excessive force and then computes the hold torque (``stop_check``)."""

    def __init__(self, config=ProtectiveStopConfig()):
        """Start unlatched."""
        self.config = config
        self.params = stop_params(config)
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
        latch, force_ok, magnitude, speed, hold_x, hold_y = stop_check(
            self.params, force[0], force[1], tool[0], tool[1], velocity[0], velocity[1])
        if latch:
            self.latch(k, force_ok, magnitude, speed, (hold_x, hold_y))
        return latch

    def latch(self, k, force_ok, magnitude, speed, hold):
        """Latch at step k with what ``stop_check`` returned (the hold point ``hold``)."""
        self.latched, self.latch_step, self.latch_force = True, k, magnitude
        self.reason = stop_reason(self.config, force_ok, magnitude, speed)
        self.hold = hold

    def torque(self, tool, velocity, jacobian):
        """Return the hold torque J^T (K_h (X_hold - X) - B_h Xdot) (two scalars)."""
        return stop_torque(self.params, self.hold[0], self.hold[1], tool[0], tool[1],
                           velocity[0], velocity[1], *jacobian)


def stop_params(c):
    """Return (force_limit, speed_limit, hold_stiffness, hold_damping, retreat) as floats."""
    return (float(c.force_limit), float(c.speed_limit), float(c.hold_stiffness),
            float(c.hold_damping), float(c.retreat))


def stop_reason(config, force_ok, magnitude, speed):
    """Return why the stop latched, from what ``stop_check`` returned."""
    if not force_ok:
        return f'|F_e| = {magnitude:.1f} N > {config.force_limit} N'
    return f'tool speed {speed:.2f} m/s > {config.speed_limit} m/s'


@kernel
def stop_check(p, fx, fy, x, y, vx, vy):
    """Return (latch, force_ok, |F_e|, speed, hold x, hold y) of a reading (module doc)."""
    force_limit, speed_limit, retreat = p[0], p[1], p[4]
    magnitude = math.hypot(fx, fy)
    speed = math.hypot(vx, vy)
    force_ok = math.isfinite(magnitude) and magnitude <= force_limit
    speed_ok = math.isfinite(speed) and speed <= speed_limit
    if force_ok and speed_ok:
        return False, force_ok, magnitude, speed, x, y
    if math.isfinite(magnitude) and magnitude > 0.0:
        r = retreat / magnitude
        return True, force_ok, magnitude, speed, x - r * fx, y - r * fy
    return True, force_ok, magnitude, speed, x, y


@kernel
def stop_torque(p, hold_x, hold_y, x, y, vx, vy, j11, j12, j21, j22):
    """Return the hold torque J^T (K_h (X_hold - X) - B_h Xdot) (two scalars)."""
    stiffness, damping = p[2], p[3]
    fx = stiffness * (hold_x - x) - damping * vx
    fy = stiffness * (hold_y - y) - damping * vy
    return j11 * fx + j21 * fy, j12 * fx + j22 * fy
