"""QoS profiles in the YAML form rosbag2 stores as 'offered_qos_profiles' channel metadata.

rosbag2 (bag format version 9, Jazzy) writes a YAML sequence of mappings with the keys history,
depth, reliability, durability, deadline, lifespan, liveliness, liveliness_lease_duration and
avoid_ros_namespace_conventions; policies as lower-case strings ('keep_last', 'reliable', ...),
durations as {sec, nsec}. This module holds a plain description of a profile (no rclpy) and the
conversion to and from that text.
"""

import dataclasses

import yaml

INFINITE_NS = 9223372036854775807
"""RMW_DURATION_INFINITE in nanoseconds: written as sec 9223372036, nsec 854775807."""

_KEYS = (
    'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
    'liveliness_lease_duration', 'avoid_ros_namespace_conventions',
)


@dataclasses.dataclass(frozen=True)
class QosDescription:
    """One QoS profile with policies as rmw strings and durations in nanoseconds."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False


def _duration(nanoseconds):
    sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def to_yaml(profiles):
    """Serialize QoS descriptions to the rosbag2 offered_qos_profiles text ('' for none)."""
    if not profiles:
        return ''
    items = [{
        'history': p.history,
        'depth': int(p.depth),
        'reliability': p.reliability,
        'durability': p.durability,
        'deadline': _duration(p.deadline_ns),
        'lifespan': _duration(p.lifespan_ns),
        'liveliness': p.liveliness,
        'liveliness_lease_duration': _duration(p.liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(p.avoid_ros_namespace_conventions),
    } for p in profiles]
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False)


def from_yaml(text):
    """Parse rosbag2 offered_qos_profiles text back to QoS descriptions."""
    if not text:
        return []
    profiles = []
    for item in yaml.safe_load(text) or []:
        missing = [key for key in _KEYS if key not in item]
        if missing:
            raise ValueError(f'QoS profile lacks {", ".join(missing)}')

        def ns(duration):
            return int(duration['sec']) * 1_000_000_000 + int(duration['nsec'])

        profiles.append(QosDescription(
            history=str(item['history']), depth=int(item['depth']),
            reliability=str(item['reliability']), durability=str(item['durability']),
            deadline_ns=ns(item['deadline']), lifespan_ns=ns(item['lifespan']),
            liveliness=str(item['liveliness']),
            liveliness_lease_duration_ns=ns(item['liveliness_lease_duration']),
            avoid_ros_namespace_conventions=bool(item['avoid_ros_namespace_conventions'])))
    return profiles
