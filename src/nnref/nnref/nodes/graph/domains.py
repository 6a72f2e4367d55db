"""Which ROS domains other graphs use: the scripts' check before they start (issue 19, item 1).

Two graphs on one domain answer each other's plants. So a script either takes a domain of its
own (``free``: no participant on it) or, on the domain it is given, refuses to start a node
whose name already runs there (``running``). Each call looks at the ROS graph once: a
participant per domain, polled for ``DISCOVERY_S`` wall seconds (DDS discovery of the others
takes up to 3 s on one machine), returning early once the answer is known.

A node that was SIGKILLed (or is stopped) does not show: a new participant learns of the
others from their answers to its announcement (simple discovery), and a dead one cannot
answer, so its restart is not refused while the older participants wait for its lease to end.

Command line (for scripts/lib/graph.sh), on the environment's ROS (scripts/env.sh)::

    python -m nnref.nodes.graph.domains running [NAME...]  # on $ROS_DOMAIN_ID (default 0):
                                                           # the NAMEs running, one a line
                                                           # (none given: every nnref node)
    python -m nnref.nodes.graph.domains free DOMAIN...     # the DOMAINs nobody uses, in order
"""

import argparse
import os
import sys
import time

from nnref.lockstep.topics import NODE_NAMES

DISCOVERY_S = 4.0
"""Wall seconds the graph is watched before a domain counts as free or a name as absent. A
running node showed 0.0-3.0 s after the probe started (20 probes on the loaded 2-core machine,
median 1.1 s): when the first announcements cross, the next comes 3 s later."""
POLL_S = 0.05
OWN_TOPICS = {'/rosout', '/parameter_events'}
"""The topics of the helper's own node."""
HELPER = 'nnref_domain_check'


class _Probe:
    """A node of its own context on one domain, to read that domain's graph."""

    def __init__(self, domain):
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        self.domain = domain
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(HELPER, context=self.context,
                                      start_parameter_services=False,
                                      enable_rosout=False)

    def names(self):
        """Return the node names seen on the domain (without this helper)."""
        return {name for name, _ in self.node.get_node_names_and_namespaces()
                if not name.startswith(HELPER)}

    def used(self):
        """Return True if any other participant shows on the domain (a node or a topic)."""
        topics = {t for t, _ in self.node.get_topic_names_and_types()} - OWN_TOPICS
        return bool(self.names() or topics)

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _watch(done, seconds):
    """Poll until ``done()`` or ``seconds`` passed."""
    deadline = time.monotonic() + seconds
    while not done() and time.monotonic() < deadline:
        time.sleep(POLL_S)


def running(names, domain, seconds=DISCOVERY_S):
    """Return the ``names`` of nodes that run on ``domain``, in the order given."""
    probe = _Probe(domain)
    try:
        wanted = set(names)
        _watch(lambda: wanted & probe.names(), seconds)
        seen = probe.names()
    finally:
        probe.close()
    return [name for name in names if name in seen]


def free(domains, seconds=DISCOVERY_S):
    """Return the ``domains`` on which no other participant shows, in the order given.

    All are watched at once, a participant each, for ``seconds`` (early only when every one
    is used).
    """
    probes, used = [], set()
    try:
        for domain in domains:
            probes.append(_Probe(domain))

        def all_used():
            used.update(p.domain for p in probes if p.domain not in used and p.used())
            return len(used) == len(probes)
        _watch(all_used, seconds)
        return [p.domain for p in probes if p.domain not in used]
    finally:
        for probe in probes:
            probe.close()


def main(argv=None):
    """Print the running names or the free domains (see the module)."""
    parser = argparse.ArgumentParser(prog='python -m nnref.nodes.graph.domains')
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('running', help='the NAMEs of nodes that run on $ROS_DOMAIN_ID')
    run.add_argument('names', nargs='*', metavar='NAME', help='default: every nnref node')
    pick = sub.add_parser('free', help='the DOMAINs no other participant uses')
    pick.add_argument('domains', nargs='+', type=int, metavar='DOMAIN')
    args = parser.parse_args(argv)
    if args.command == 'running':
        found = running(args.names or list(NODE_NAMES),
                        int(os.environ.get('ROS_DOMAIN_ID') or 0))
    else:
        found = free(args.domains)
    for item in found:
        print(item)
    return 0


if __name__ == '__main__':
    sys.exit(main())
