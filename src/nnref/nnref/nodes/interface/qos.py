"""The QoS of the interface topics, and its description for the bags' metadata."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from nnref.bag.qos import QosDescription
from nnref.lockstep.topics import REPLAY_DEPTH


def reliable(depth):
    """Return a reliable, volatile, keep-last(``depth``) profile."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


STEP_QOS = reliable(REPLAY_DEPTH)
"""Every step topic (lockstep loses nothing: reliable, and deep enough for any backlog)."""


def describe_qos(profile):
    """Convert an rclpy QoSProfile to a plain QosDescription."""
    def name(policy):
        return policy.name.lower()

    return QosDescription(
        history=name(profile.history), depth=int(profile.depth),
        reliability=name(profile.reliability), durability=name(profile.durability),
        deadline_ns=profile.deadline.nanoseconds, lifespan_ns=profile.lifespan.nanoseconds,
        liveliness=name(profile.liveliness),
        liveliness_lease_duration_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))
