"""The public topic interface: names, QoS, frames and message conversion at the node edge."""

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Transform, Twist, Vector3Stamped, WrenchStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from nnref.bag.topics import (  # noqa: F401 (re-exported: the node side of the interface)
    CLOCK,
    CORRECTION,
    DESIRED_TRAJECTORY,
    DIAGNOSTICS,
    JOINT_COMMAND,
    JOINT_NAMES,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.core.signals import Measurement

# ROS-free, shared with the analysis of bags; re-exported under the node-side name.
from nnref.core.signals import reference_from_trajectory as reference_from_msg  # noqa: F401

BASE_FRAME = 'base_link'
TOOL_FRAME = 'tool0'

# Lockstep loses nothing: reliable delivery, and a history deep enough for any backlog.
STEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class StepClock:
    """Conversion between control-step indices k, sim time t_k = k * period and stamps."""

    def __init__(self, period):
        """Use the control ``period`` [s]."""
        self.period = period
        self._period_ns = int(round(period * 1e9))

    def stamp(self, k):
        """Return the builtin_interfaces/Time of step k."""
        ns = k * self._period_ns
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def index(self, stamp):
        """Return the step index k of a stamp (the nearest step)."""
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        return (ns + self._period_ns // 2) // self._period_ns

    def offset_ns(self, stamp, k):
        """Return how far a stamp is from the grid point of step k [ns] (0 when on it)."""
        return stamp.sec * 1_000_000_000 + stamp.nanosec - k * self._period_ns

    def time(self, k):
        """Return t_k = k * period [s], computed exactly like the core plant does."""
        return k * self.period


def joint_state_msg(stamp, q, qd, effort):
    """Return the /joint_states message of one step."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = JOINT_NAMES
    msg.position = [float(q[0]), float(q[1])]
    msg.velocity = [float(qd[0]), float(qd[1])]
    msg.effort = [float(effort[0]), float(effort[1])]
    return msg


def wrench_msg(stamp, force):
    """Return the /ft_sensor/wrench message: force the tool exerts on the wall, base frame."""
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME
    msg.wrench.force.x = float(force[0])
    msg.wrench.force.y = float(force[1])
    return msg


def target_wrench_msg(stamp, desired_force):
    """Return the /controller/target_wrench message (F_d along x)."""
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME
    msg.wrench.force.x = float(desired_force)
    return msg


def joint_command_msg(stamp, tau):
    """Return the /controller/joint_command message (effort only)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = JOINT_NAMES
    msg.effort = [float(tau[0]), float(tau[1])]
    return msg


def correction_msg(stamp, phi_p, phi_f):
    """Return the /compensator/correction message: x = phi_f, y = phi_p."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME
    msg.vector.x = float(phi_f)
    msg.vector.y = float(phi_p)
    return msg


def trajectory_msg(stamp, ref):
    """Return a one-point MultiDOFJointTrajectory holding a ReferencePoint."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME
    msg.joint_names = [TOOL_FRAME]
    tf = Transform()
    tf.translation.x, tf.translation.y = float(ref.x), float(ref.y)
    tf.rotation.w = 1.0
    vel, acc = Twist(), Twist()
    vel.linear.x, vel.linear.y = float(ref.vx), float(ref.vy)
    acc.linear.x, acc.linear.y = float(ref.ax), float(ref.ay)
    msg.points = [MultiDOFJointTrajectoryPoint(transforms=[tf], velocities=[vel],
                                               accelerations=[acc])]
    return msg


def measurement_from_msgs(t, joint_state, wrench):
    """Return the core Measurement of one step from /joint_states and /ft_sensor/wrench."""
    effort = tuple(joint_state.effort) if len(joint_state.effort) == 2 else (0.0, 0.0)
    return Measurement(t=t, q=(joint_state.position[0], joint_state.position[1]),
                       qd=(joint_state.velocity[0], joint_state.velocity[1]),
                       force=(wrench.wrench.force.x, wrench.wrench.force.y), effort=effort)
