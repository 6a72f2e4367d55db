"""How far the bag is: the newest stamp that every step topic the recorder waits for has in it.

A lockstep plant runs at most ``lockstep.recorder_lead`` steps ahead of what the recorder
reports on /recorder/progress (``nnref.lockstep.plant.RecorderPace``), so that the publishers'
keep-last histories (``REPLAY_DEPTH`` steps) still hold every message the recorder has not
received. Reporting the /joint_states written is not enough: after the recorder was stopped
(SIGSTOP) and continued, the plant's samples came in at once and the task's only when DDS
repaired them, while the plant ran on; a fresh clone's bag lacked the task's step 207 on both
its topics, evicted from the task's history before the repair came.

So ``BagProgress`` reports the oldest of the newest stamps written on /joint_states and on each
topic it tracks (the recorder's ``wait_for_topics``: the graph's other step topics). A topic
more than ``LAG`` /joint_states behind (the rest of a step arrives after its joint state) stops
holding the report back once it has stayed so for ``GIVE_UP`` s of the recorder's own waiting
(``lockstep.waiting.Wait``: a stall of the recorder is no waiting): its publisher is gone (a
killed compensator; its steps will never come). It counts again from its next message. A loop
that stands still (a node stopped or waiting) leaves every topic within ``LAG``: nothing is
given up. A topic that was never written holds the report back the same way (nothing is
reported before).
"""

from nnref.lockstep.topics import STEP_CLOCK
from nnref.lockstep.waiting import Wait

GIVE_UP = 5.0
"""s of waiting after which a topic behind /joint_states no longer holds the report back (a
DDS repair after a stop came within a second)."""
LAG = 2
"""/joint_states written since a topic's newest message before it counts as lagging."""
CREDIT = 0.2
"""s one check may count (the recorder checks every ``CHECK_PERIOD``; see ``Wait``)."""
CHECK_PERIOD = 0.05
"""s between the recorder's checks of a report held back."""


class BagProgress:
    """The stamp [ns] up to which every tracked step topic is in the bag (see the module)."""

    def __init__(self, topics, give_up=GIVE_UP, credit=CREDIT):
        """Track /joint_states and ``topics`` (their newest stamps written).

        give_up: s of waiting before a topic behind /joint_states is not waited for.
        """
        if not give_up > 0.0:
            raise ValueError(f'give_up must be > 0 s, not {give_up}')
        self.give_up = give_up
        self.newest = dict.fromkeys((STEP_CLOCK, *topics))  # [ns]; None: nothing written
        self.given_up = set()
        self._waits = {topic: Wait(credit) for topic in self.newest if topic != STEP_CLOCK}
        self._states = 0  # /joint_states written (each newer than the one before)
        self._states_at = dict.fromkeys(self._waits, 0)  # _states when a topic last advanced

    def written(self, topic, stamp):
        """Note that a message of ``topic`` stamped ``stamp`` [ns] was written."""
        newest = self.newest.get(topic, False)
        if newest is False or (newest is not None and stamp <= newest):
            return
        self.newest[topic] = stamp
        if topic == STEP_CLOCK:
            self._states += 1
        else:
            self._states_at[topic] = self._states
            self._waits[topic].stop()
            self.given_up.discard(topic)

    def report(self, now):
        """Return the stamp [ns] to report at ``now`` [s] (any monotonic clock), or None.

        Also the check of the waiting: a topic more than ``LAG`` /joint_states behind for
        ``give_up`` s of waiting joins ``given_up`` (the caller logs it).
        """
        states = report = self.newest[STEP_CLOCK]
        if states is None:
            return None
        held = False
        for topic, wait in self._waits.items():
            newest = self.newest[topic]
            if topic in self.given_up or (newest is not None and newest >= states):
                continue
            if self._states - self._states_at[topic] <= LAG:
                wait.stop()  # within a step or two: the loop, not the topic
            elif not wait.waiting:
                wait.start(now)
            elif wait.check(now, self.give_up):
                self.given_up.add(topic)
                continue
            if newest is None:
                held = True
            else:
                report = min(report, newest)
        return None if held else report

    def behind(self):
        """Return the topics that hold the report back now (waited for, not given up)."""
        return sorted(topic for topic, wait in self._waits.items()
                      if wait.waiting and topic not in self.given_up)
