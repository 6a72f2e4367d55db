"""Repeats of a step message: the same topic, the same stamp and the same bytes, again.

In lockstep the plant publishes a step again when its answer looks lost
(``nnref.lockstep.plant.Resend``), and every node answers a re-published step again,
identically (``StepJoin``). A stopped node can make that happen without anything lost: it
acknowledged step k, was stopped before it answered and stayed stopped through the plant's
waits (measured: the trajectory, SIGSTOPped 10 s; the bag held step 203 twice on four topics).
The recorder writes such a message once and counts the repeats. A message with a stamp already
written but other bytes is written: a node that answered a step differently is not hidden.
"""

from collections import OrderedDict

from nnref.lockstep.topics import ENDPOINTS, REPLAY_DEPTH

STEP_TOPICS = frozenset(topic for endpoints in ENDPOINTS.values()
                        for topic in endpoints.publishes)
"""The topics the graph's nodes publish once per step (not /diagnostics: a status)."""


class Repeats:
    """Remembers the newest ``depth`` stamps of each step topic and their bytes."""

    def __init__(self, depth=REPLAY_DEPTH):
        """Keep ``depth`` stamps per topic (a re-published step is the newest or close to it)."""
        if depth < 1:
            raise ValueError(f'depth must be >= 1, not {depth}')
        self.depth = depth
        self.count = 0
        self._seen = {}

    def repeated(self, topic, stamp, data):
        """Return True (and count it) if this message was seen already; else remember it.

        topic: the topic name; stamp: its leading stamp [ns] (None: not a step message);
        data: its serialized bytes.
        """
        if stamp is None or topic not in STEP_TOPICS:
            return False
        seen = self._seen.setdefault(topic, OrderedDict())
        payloads = seen.get(stamp)
        if payloads is not None and data in payloads:
            self.count += 1
            return True
        if payloads is None:
            seen[stamp] = payloads = []
            if len(seen) > self.depth:
                seen.popitem(last=False)
        payloads.append(bytes(data))
        return False
