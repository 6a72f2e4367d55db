"""Whether a bag is the complete record of one run (issue 19, items 1 and 2; ROS-free).

- **Void**: a second publisher appeared on a plant topic during the run (``/joint_states``,
  ``/ft_sensor/wrench``, ``/clock``): another graph on the domain, or a foreign node, fed the
  nodes samples that were not this plant's (two demos on one domain answered each other's
  plants: torques off the core by up to 25.7 N m). Every graph node reports it in its
  /diagnostics as the fault ``second_publisher: more than one publisher on /joint_states (2),
  ...`` (``runtime.node.NnrefNode.check_publishers``); one such status in the bag voids it.
- **Complete**: every step 0 .. N-1 is on every step topic of the graph
  (``graph.spec.Graph.step_topics``). A step is a message's stamp over the period.

Command line (the scripts' check at the end of a recorded run)::

    python -m nnref.analysis.integrity BAG [--steps N --period S] [TOPIC ...]

prints one line per problem (``BAG: void: ...``, ``BAG: TOPIC misses M of N steps (first:
...)``) and exits 1, or prints nothing and exits 0.
"""

import argparse
import re
import sys

from nnref.analysis.reader import BagError, read_bag
from nnref.lockstep.topics import DIAGNOSTICS, ENDPOINTS

PLANT_TOPICS = ENDPOINTS['plant'].publishes
"""The topics only the plant publishes (its /clock, /joint_states, /ft_sensor/wrench)."""
_SECOND = re.compile(r'second_publisher: more than one publisher on ((?:/[\w/]+ \(\d+\)(?:, )?)+)')
_TOPIC = re.compile(r'(/[\w/]+) \((\d+)\)')
FIRST_SHOWN = 5
"""Missing steps a line names at most."""


def second_publishers(diagnostics):
    """Return {plant topic: {node reporting it}} of the second publishers in /diagnostics.

    diagnostics: [(log_time_ns, DiagnosticArray)] of a bag.
    """
    found = {}
    for _, msg in diagnostics:
        for status in msg.status:
            for match in _SECOND.finditer(status.message):
                for topic, _ in _TOPIC.findall(match.group(1)):
                    if topic in PLANT_TOPICS:
                        found.setdefault(topic, set()).add(status.name)
    return found


def void_reason(diagnostics):
    """Return why a run is void (one phrase), or '' (see ``second_publishers``)."""
    found = second_publishers(diagnostics)
    if not found:
        return ''
    nodes = sorted(set().union(*found.values()))
    return (f"a second publisher on {', '.join(sorted(found))} during the run (reported by "
            f"{', '.join(nodes)}): another graph or a foreign node on the ROS domain")


def missing_steps(messages, topics, steps, period):
    """Return {topic: [missing steps]} of the ``topics`` lacking a step of 0 .. steps-1.

    messages: topic -> [(log_time_ns, message)]; period: the step period [s].
    """
    period_ns = period * 1e9
    missing = {}
    for topic in topics:
        present = set()
        for _, msg in messages.get(topic, []):
            stamp = msg.header.stamp
            present.add(round((stamp.sec * 1_000_000_000 + stamp.nanosec) / period_ns))
        lacking = [k for k in range(steps) if k not in present]
        if lacking:
            missing[topic] = lacking
    return missing


def problems(path, topics=(), steps=0, period=0.0):
    """Return the problem lines of bag ``path`` (its void reason, its missing steps)."""
    bag = read_bag(path, topics=(*topics, DIAGNOSTICS))
    lines = []
    reason = void_reason(bag.messages.get(DIAGNOSTICS, []))
    if reason:
        lines.append(f'{path}: void: {reason}')
    for topic, lacking in missing_steps(bag.messages, topics, steps, period).items():
        first = ', '.join(map(str, lacking[:FIRST_SHOWN])) + \
            (', ...' if len(lacking) > FIRST_SHOWN else '')
        lines.append(f'{path}: {topic} misses {len(lacking)} of {steps} steps (first: '
                     f'{first})')
    return lines


def main(argv=None):
    """Print the problems of a bag, one a line; exit 1 if it has any (see the module)."""
    parser = argparse.ArgumentParser(prog='python -m nnref.analysis.integrity',
                                     description='Is a bag the complete record of one run?')
    parser.add_argument('bag', metavar='BAG')
    parser.add_argument('topics', nargs='*', metavar='TOPIC',
                        help='topics that need every step 0 .. N-1')
    parser.add_argument('--steps', type=int, default=0, metavar='N', help='steps of the run')
    parser.add_argument('--period', type=float, default=0.005, metavar='S',
                        help='step period [s] (default 0.005)')
    args = parser.parse_args(argv)
    if not args.period > 0.0:
        parser.error('--period needs a positive number of seconds')
    try:
        lines = problems(args.bag, args.topics, args.steps, args.period)
    except BagError as exc:
        lines = [str(exc)]
    for line in lines:
        print(line)
    return 1 if lines else 0


if __name__ == '__main__':
    sys.exit(main())
