"""The messages of a bag that the graph used, one per control step (issue 16, item 14).

A bag holds every message published on a recorded topic, also those of a foreign participant
that the graph rejected (a 3-joint state, a reference the sealed controller refused). The
metrics must come from what the graph used, so the analysis keeps, per control step (a stamp
of the plant's samples):

- ``/joint_states``: the first sample with exactly the plant's two joints (by name, any order)
  and finite positions and velocities; ``/ft_sensor/wrench``: the first finite sample. The
  stamps of these plant samples are the control steps.
- ``/controller/reference_trajectory``: the reference the sealed controller accepted, found by
  replaying the controller's own ``ReferenceGuard`` (default limits, lockstep rules: frame,
  finite, workspace, limits, rate, conflict, offset from the measured tool) over each step's
  references in recorded order.
- ``/controller/target_wrench``, ``/desired_trajectory``, ``/compensator/correction``: the first
  finite, well-formed sample of each control step.

A later sample of a step equal to the kept one (a step the graph re-published) is dropped
without a word. Every other dropped message is counted by topic and reason: 'not_plant_joints',
'malformed', 'non_finite', 'not_a_plant_step', 'conflict' (a second, different sample of a
step), and the guard's reasons for references. The report states these counts in its note,
with the rejections the controller itself reported in /diagnostics, so what was counted is
always said; a foreign sample that looks exactly like the graph's and comes first cannot be
told apart (the note cannot mention it).
"""

import dataclasses
import math
import statistics

from nnref.analysis.kinematics import LINK_LENGTHS, tool_position
from nnref.core.reference_guard import ReferenceGuard
from nnref.core.signals import reference_from_trajectory
from nnref.lockstep import topics

STEP_TOPICS = (topics.JOINT_STATES, topics.WRENCH, topics.REFERENCE_TRAJECTORY,
               topics.TARGET_WRENCH, topics.DESIRED_TRAJECTORY, topics.CORRECTION)


class _Unused(Exception):
    """A message the graph did not use; the argument is the reason."""


@dataclasses.dataclass
class Selection:
    """The used messages of a bag and the count of the others."""

    messages: dict
    """Topic -> [(log_time_ns, message)]: the step topics reduced to what the graph used, the
    other topics unchanged."""
    ignored: dict
    """Topic -> {reason: count} of the dropped messages (repeats of a step not counted)."""
    controller_rejected: int = None
    """References the controller reported rejected in its last /diagnostics (None: none)."""

    def note(self):
        """Return one line saying what was left out, or '' when nothing was."""
        if not self.ignored:
            return ''
        parts = []
        for topic, reasons in self.ignored.items():
            detail = ', '.join(f'{reason} {count}' for reason, count in sorted(reasons.items()))
            parts.append(f'{topic} {sum(reasons.values())} ({detail})')
        text = 'left out messages the graph did not use: ' + '; '.join(parts)
        if self.controller_rejected is not None:
            text += f'; the controller reported {self.controller_rejected} rejected references'
        return text


def _stamp_ns(msg):
    stamp = msg.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _finite(values):
    values = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in values):
        raise _Unused('non_finite')
    return values


def _joint_state(msg):
    names = list(msg.name)
    if (sorted(names) != sorted(topics.JOINT_NAMES) or len(msg.position) != 2
            or len(msg.velocity) != 2):
        raise _Unused('not_plant_joints')
    order = [names.index(name) for name in topics.JOINT_NAMES]
    return _finite([msg.position[i] for i in order] + [msg.velocity[i] for i in order])


def _wrench(msg):
    force = msg.wrench.force
    return _finite((force.x, force.y, force.z))


def _target(msg):
    return _finite((msg.wrench.force.x,))


def _trajectory(msg):
    try:
        point = reference_from_trajectory(msg)
    except (ValueError, IndexError, AttributeError):
        raise _Unused('malformed') from None
    return _finite(dataclasses.astuple(point))


def _correction(msg):
    return _finite((msg.vector.x, msg.vector.y))


VALUES = {topics.JOINT_STATES: _joint_state, topics.WRENCH: _wrench,
          topics.TARGET_WRENCH: _target, topics.DESIRED_TRAJECTORY: _trajectory,
          topics.CORRECTION: _correction}
"""Topic -> the values the analysis reads from a message (raises _Unused for a bad one)."""


class _Counter:
    def __init__(self):
        self.ignored = {}

    def add(self, topic, reason):
        reasons = self.ignored.setdefault(topic, {})
        reasons[reason] = reasons.get(reason, 0) + 1


def _valid(topic, entries, counter):
    """Return [(stamp_ns, value, entry)] of the well-formed messages of a topic."""
    valid = []
    for entry in entries:
        try:
            valid.append((_stamp_ns(entry[1]), VALUES[topic](entry[1]), entry))
        except _Unused as unused:
            counter.add(topic, unused.args[0])
    return valid


def _first_per_step(topic, valid, steps, counter):
    """Keep the first sample of each step; count the others (equal repeats silently)."""
    kept, first = [], {}
    for stamp, value, entry in valid:
        if stamp not in steps:
            counter.add(topic, 'not_a_plant_step')
        elif stamp not in first:
            first[stamp] = value
            kept.append(entry)
        elif value != first[stamp]:
            counter.add(topic, 'conflict')
    return kept, first


def _step_indices(steps):
    """Return stamp -> control-step index, with the period the median stamp difference."""
    ordered = sorted(steps)
    if len(ordered) < 2:
        return {stamp: index for index, stamp in enumerate(ordered)}
    period = statistics.median(b - a for a, b in zip(ordered, ordered[1:]))
    return {stamp: int(round((stamp - ordered[0]) / period)) for stamp in ordered}


def _accepted_references(entries, steps, joints, link_lengths, counter):
    """Replay the controller's ReferenceGuard; return the references it used, one per step."""
    topic = topics.REFERENCE_TRAJECTORY
    by_step = {}
    for entry in entries:
        stamp = _stamp_ns(entry[1])
        if stamp not in steps:
            counter.add(topic, 'not_a_plant_step')
        else:
            by_step.setdefault(stamp, []).append(entry)
    guard = ReferenceGuard()
    index = _step_indices(steps)
    stamps = sorted(joints)
    x, y = tool_position([joints[stamp][:2] for stamp in stamps], link_lengths)
    tools = {stamp: (float(x[i]), float(y[i])) for i, stamp in enumerate(stamps)}
    kept = []
    for stamp in sorted(by_step):
        k = index[stamp]
        accepted = None
        for entry in by_step[stamp]:
            msg = entry[1]
            try:
                point = reference_from_trajectory(msg)
            except (ValueError, IndexError, AttributeError):
                counter.add(topic, 'malformed')
                continue
            reason = guard.offer(k, msg.header.frame_id, point, k_now=k, k_done=k - 1)
            if reason is not None:
                counter.add(topic, reason)
            elif accepted is None:
                accepted = entry  # later accepted ones are exact repeats of it
        held = guard.held
        guard.select(k, tools.get(stamp))
        if accepted is not None and guard.held == held and guard.last_valid_step == k:
            kept.append(accepted)
        elif accepted is not None:
            counter.add(topic, 'offset')
    return kept


def _controller_rejected(entries):
    """Return the references the controller reported rejected last, or None."""
    total = None
    for _, msg in entries:
        for status in msg.status:
            if status.name != 'controller':
                continue
            try:
                total = sum(int(kv.value) for kv in status.values
                            if kv.key.startswith('references_rejected_'))
            except ValueError:
                pass  # not the controller's counters
    return total


def select_used(messages, link_lengths=LINK_LENGTHS):
    """Return the Selection of a bag's messages (topic -> [(log_time_ns, message)])."""
    counter = _Counter()
    used = dict(messages)
    plant = {topic: _valid(topic, messages.get(topic, []), counter)
             for topic in (topics.JOINT_STATES, topics.WRENCH)}
    steps = {stamp for valid in plant.values() for stamp, _, _ in valid}
    joints = {}
    for topic, valid in plant.items():
        if topic in messages:
            used[topic], first = _first_per_step(topic, valid, steps, counter)
            if topic == topics.JOINT_STATES:
                joints = first
    for topic in (topics.TARGET_WRENCH, topics.DESIRED_TRAJECTORY, topics.CORRECTION):
        if topic in messages:
            used[topic], _ = _first_per_step(
                topic, _valid(topic, messages[topic], counter), steps, counter)
    if topics.REFERENCE_TRAJECTORY in messages:
        used[topics.REFERENCE_TRAJECTORY] = _accepted_references(
            messages[topics.REFERENCE_TRAJECTORY], steps, joints, link_lengths, counter)
    return Selection(messages=used, ignored=counter.ignored,
                     controller_rejected=_controller_rejected(
                         messages.get(topics.DIAGNOSTICS, [])))
