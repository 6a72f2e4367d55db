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
"""Every step topic (reliable, and deep enough for any backlog of the graph's own)."""
LOCKSTEP_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
"""A lockstep node's step subscriptions: keep all. Reliable samples are never dropped from the
subscriber's queue: with a foreign flood on an input, a keep-last queue pushed the plant's
sample of a step out before the node read it (measured: a 5 s stall, 'command_timeout'); a full
queue refuses new samples instead, and the plant's publisher delivers its sample again."""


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
