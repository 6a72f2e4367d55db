"""Plain value types that cross the boundaries between plant, task, compensator and controller.

These are the ROS-free twins of the topic messages: the nodes convert messages to and from
them at the edge and nowhere else.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class ReferencePoint:
    """One point of a Cartesian tool trajectory in the base frame.

    x, y [m], vx, vy [m/s], ax, ay [m/s^2]. In the force-controlled direction x this is the
    environment-position estimate X'_e and its derivatives (eq. 10); in the position-controlled
    direction y it is X_d.
    """

    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    ax: float = 0.0
    ay: float = 0.0


def reference_tuple(r):
    """Return a ReferencePoint as the tuple (x, y, vx, vy, ax, ay) the kernels take."""
    return (r.x, r.y, r.vx, r.vy, r.ax, r.ay)


@dataclass(frozen=True)
class Measurement:
    """What the robot's sensors report at one control step.

    t [s]; q, qd: joint angles [rad] and velocities [rad/s], tuples of two; force: the
    force/torque-sensor reading (F_x, F_y) [N] of the force the tool exerts on the wall
    (F_x > 0 while pressing); effort: the joint torques applied during the previous step [N·m].
    """

    t: float
    q: tuple
    qd: tuple
    force: tuple
    effort: tuple = (0.0, 0.0)


def reference_from_trajectory(msg):
    """Return the ReferencePoint of a one-point MultiDOFJointTrajectory; ValueError if malformed.

    ``msg`` is any object with the message's fields: an rclpy message at a node's edge or a
    message decoded from a bag. Missing velocities or accelerations are zero.
    """
    if len(msg.points) != 1 or len(msg.points[0].transforms) != 1:
        raise ValueError('expected exactly one point with one transform')
    p = msg.points[0]
    tr = p.transforms[0].translation
    vel = p.velocities[0].linear if p.velocities else None
    acc = p.accelerations[0].linear if p.accelerations else None
    return ReferencePoint(x=tr.x, y=tr.y,
                          vx=vel.x if vel else 0.0, vy=vel.y if vel else 0.0,
                          ax=acc.x if acc else 0.0, ay=acc.y if acc else 0.0)
