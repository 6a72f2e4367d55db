"""The interface's messages: types per topic, frames, the step clock and the conversions.

Every message of the graph is converted here, at the node edge, and nowhere else. The
``*_msg`` functions build a message, or fill ``into`` (a message of the same kind built by them
before) in place: a node keeps one message per publisher and refills it every step, since
``publish`` serializes it at once (building the nested messages anew cost more than the rest
of a node's step).
"""

import math
from typing import NamedTuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Transform, Twist, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from nnref.core.signals import Measurement

# ROS-free, shared with the analysis of bags; re-exported under the node-side name.
from nnref.core.signals import reference_from_trajectory as reference_from_msg  # noqa: F401
from nnref.lockstep.topics import (
    CLOCK,
    CORRECTION,
    DESIRED_TRAJECTORY,
    DIAGNOSTICS,
    JOINT_COMMAND,
    JOINT_NAMES,
    JOINT_STATES,
    RECORDER_PROGRESS,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)

BASE_FRAME = 'base_link'
TOOL_FRAME = 'tool0'

MESSAGE_TYPES = {
    CLOCK: Clock,
    JOINT_STATES: JointState,
    WRENCH: WrenchStamped,
    DESIRED_TRAJECTORY: MultiDOFJointTrajectory,
    REFERENCE_TRAJECTORY: MultiDOFJointTrajectory,
    TARGET_WRENCH: WrenchStamped,
    JOINT_COMMAND: JointState,
    CORRECTION: Vector3Stamped,
    DIAGNOSTICS: DiagnosticArray,
    RECORDER_PROGRESS: Clock,
}
"""Topic -> message class (the classes ``topics.INTERFACE_TYPES`` names)."""


class StepClock:
    """Conversion between control-step indices k, sim time t_k = k * period and stamps."""

    def __init__(self, period):
        """Use the control ``period`` [s]."""
        self.period = period
        self._period_ns = int(round(period * 1e9))
        self._stamped = (None, None)  # the last (k, Time) of stamp()

    def stamp(self, k):
        """Return the builtin_interfaces/Time of step k (do not modify it: it is reused)."""
        last, stamp = self._stamped
        if k != last:
            ns = k * self._period_ns
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            self._stamped = (k, stamp)
        return stamp

    def index(self, stamp):
        """Return the step index k of a stamp (the nearest step)."""
        return self.locate(stamp)[0]

    def locate(self, stamp):
        """Return (k, offset): the nearest step and how far the stamp is from it [ns]."""
        return self.locate_ns(stamp.sec * 1_000_000_000 + stamp.nanosec)

    def locate_ns(self, ns):
        """Return (k, offset) of a time in ns (see ``locate``)."""
        k = (ns + self._period_ns // 2) // self._period_ns
        return k, ns - k * self._period_ns

    def time(self, k):
        """Return t_k = k * period [s], computed exactly like the core plant does."""
        return k * self.period


def _stamp(header, stamp):
    t = header.stamp
    t.sec, t.nanosec = stamp.sec, stamp.nanosec


def clock_msg(stamp, into=None):
    """Return the /clock message of one step."""
    if into is None:
        into = Clock()
    t = into.clock
    t.sec, t.nanosec = stamp.sec, stamp.nanosec
    return into


def joint_state_msg(stamp, q, qd, effort, into=None):
    """Return the /joint_states message of one step."""
    if into is None:
        into = JointState(name=list(JOINT_NAMES), position=[0.0, 0.0], velocity=[0.0, 0.0],
                          effort=[0.0, 0.0])
    _stamp(into.header, stamp)
    into.position[0], into.position[1] = float(q[0]), float(q[1])
    into.velocity[0], into.velocity[1] = float(qd[0]), float(qd[1])
    into.effort[0], into.effort[1] = float(effort[0]), float(effort[1])
    return into


def joint_command_msg(stamp, tau, into=None):
    """Return the /controller/joint_command message (effort only)."""
    if into is None:
        into = JointState(name=list(JOINT_NAMES), effort=[0.0, 0.0])
    _stamp(into.header, stamp)
    into.effort[0], into.effort[1] = float(tau[0]), float(tau[1])
    return into


def wrench_msg(stamp, force, into=None):
    """Return the /ft_sensor/wrench message: force the tool exerts on the wall, base frame."""
    if into is None:
        into = WrenchStamped()
        into.header.frame_id = BASE_FRAME
    _stamp(into.header, stamp)
    f = into.wrench.force
    f.x, f.y = float(force[0]), float(force[1])
    return into


def target_wrench_msg(stamp, desired_force, into=None):
    """Return the /controller/target_wrench message (F_d along x)."""
    return wrench_msg(stamp, (desired_force, 0.0), into)


def correction_msg(stamp, phi_p, phi_f, into=None):
    """Return the /compensator/correction message: x = phi_f, y = phi_p."""
    if into is None:
        into = Vector3Stamped()
        into.header.frame_id = BASE_FRAME
    _stamp(into.header, stamp)
    v = into.vector
    v.x, v.y = float(phi_f), float(phi_p)
    return into


def trajectory_msg(stamp, ref, into=None):
    """Return a one-point MultiDOFJointTrajectory holding a ReferencePoint."""
    if into is None:
        into = MultiDOFJointTrajectory(joint_names=[TOOL_FRAME])
        into.header.frame_id = BASE_FRAME
        tf = Transform()
        tf.rotation.w = 1.0
        into.points = [MultiDOFJointTrajectoryPoint(transforms=[tf], velocities=[Twist()],
                                                    accelerations=[Twist()])]
    _stamp(into.header, stamp)
    p = into.points[0]
    tr, vel, acc = p.transforms[0].translation, p.velocities[0].linear, p.accelerations[0].linear
    tr.x, tr.y = float(ref.x), float(ref.y)
    vel.x, vel.y = float(ref.vx), float(ref.vy)
    acc.x, acc.y = float(ref.ax), float(ref.ay)
    return into


JOINT_POSITION_LIMIT = 2.0 * math.pi
"""|q| [rad] beyond which a joint state is rejected ('bounds'): one turn of a joint, which the
two-link arm pressing on its wall never makes (a normal run stays within 0 .. 2.5 rad)."""
JOINT_SPEED_LIMIT = 100.0
"""|q̇| [rad/s] beyond which a joint state is rejected ('bounds'): a tool speed of up to 80 m/s,
far above the protective stop's 1 m/s (a real fast motion is stopped, not rejected)."""
EFFORT_LIMIT = 1e4
"""|τ| [N·m] of a joint state's effort beyond which it is rejected: 50 times the torque limit."""
FORCE_SENSOR_LIMIT = 1e4
"""|F| [N] per axis of a wrench beyond which it is rejected ('bounds'): 100 times the protective
stop's force limit (a real excessive force stops the arm, it is not rejected); no 5 kg arm
can exert more, so such a reading is a broken sensor or a foreign message."""


class JointSample(NamedTuple):
    """A validated /joint_states sample, in ``JOINT_NAMES`` order (tuples of two)."""

    q: tuple
    qd: tuple
    effort: tuple


def _bounded(values, limit):
    """Return 'non_finite', 'bounds' or None for a sequence of floats."""
    for v in values:
        if not math.isfinite(v):
            return 'non_finite'
    for v in values:
        if abs(v) > limit:
            return 'bounds'
    return None


def joint_sample_from_msg(msg):
    """Return (JointSample, None) for a valid /joint_states message, else (None, reason).

    The joints are mapped by name: exactly ``JOINT_NAMES``, in any order ('names' otherwise);
    two positions and velocities, no effort or two ('malformed'); finite ('non_finite') and
    within ``JOINT_POSITION_LIMIT``, ``JOINT_SPEED_LIMIT``, ``EFFORT_LIMIT`` ('bounds').
    """
    names = msg.name
    if len(names) != 2:
        return None, 'names'
    if names[0] == JOINT_NAMES[0] and names[1] == JOINT_NAMES[1]:
        order = (0, 1)
    elif names[0] == JOINT_NAMES[1] and names[1] == JOINT_NAMES[0]:
        order = (1, 0)
    else:
        return None, 'names'
    position, velocity, effort = msg.position, msg.velocity, msg.effort
    if len(position) != 2 or len(velocity) != 2 or len(effort) not in (0, 2):
        return None, 'malformed'
    i, j = order
    q, qd = (position[i], position[j]), (velocity[i], velocity[j])
    tau = (effort[i], effort[j]) if effort else (0.0, 0.0)
    reason = (_bounded(q, JOINT_POSITION_LIMIT) or _bounded(qd, JOINT_SPEED_LIMIT)
              or _bounded(tau, EFFORT_LIMIT))
    if reason is not None:
        return None, reason
    return JointSample(q=q, qd=qd, effort=tau), None


def force_from_msg(msg):
    """Return ((F_x, F_y), None) for a valid /ft_sensor/wrench message, else (None, reason).

    The wrench must be given in ``BASE_FRAME`` ('frame'), finite ('non_finite') and within
    ``FORCE_SENSOR_LIMIT`` on every axis ('bounds').
    """
    if msg.header.frame_id != BASE_FRAME:
        return None, 'frame'
    f, t = msg.wrench.force, msg.wrench.torque
    reason = _bounded((f.x, f.y, f.z, t.x, t.y, t.z), FORCE_SENSOR_LIMIT)
    if reason is not None:
        return None, reason
    return (f.x, f.y), None


def measurement_from_msgs(t, joint_sample, force):
    """Return the core Measurement of one step from its JointSample and force (F_x, F_y)."""
    return Measurement(t=t, q=joint_sample.q, qd=joint_sample.qd, force=force,
                       effort=joint_sample.effort)
