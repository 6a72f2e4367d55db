"""Recorder node: writes the interface topics as serialized CDR to one rosbag2-style MCAP file.

Subscriptions are raw (exact CDR bytes as received, so strict readers decode every message),
reliable, volatile, keep_last(queue_depth). The channel of a topic is created at its first
message, with the QoS profiles its publishers offer as rosbag2 'offered_qos_profiles' metadata.
With ``stamp_log_time`` (default) the log time of a message is its leading stamp
(header.stamp, or the clock value of /clock): the sim time of its step. Messages without one,
and all messages with ``stamp_log_time`` false, are logged with the wall-clock reception time.
A step message received again with the same stamp and bytes (a step the plant published again,
answered again identically) is written once and counted (``nnref.bag.repeats``).
The recorder does not run on ROS time (``use_sim_time`` false): rclpy's time source dies on a
/clock before 0 s, and a foreign one must not stop the recording.

Nothing lost at the start of a lockstep run: the plant takes its first step once every
/joint_states subscriber it waits for is there. With ``wait_for_topics`` the recorder subscribes
to /joint_states only once each of those topics has a matched publisher, so the plant cannot
start before the recorder hears the whole graph (DDS discovery of one participant can lag the
others by seconds on a loaded machine). Nothing lost when the recorder lags (stopped, then
continued): /recorder/progress reports how far the bag is on /joint_states and every topic of
``wait_for_topics`` (``nnref.bag.progress``), and the lockstep plant does not run ahead of it
by more than its ``lockstep.recorder_lead``.

Faults (issue 16): a message whose stamp is no valid MCAP log time (before 1970) is recorded
with the reception time as log time, its bytes unchanged, counted per topic and reported once
per topic. A write that fails (a full disk) stops the recording with one error line; the bag is
cut back to its last complete chunk (``nnref.bag.writer.BagWriteError``) and the process exits
1 without a traceback, so the scripts can tell the cell to run on unrecorded.
"""

from dataclasses import dataclass
import importlib
import os
import time

from builtin_interfaces.msg import Time
from rclpy.clock import Clock
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.parameter import Parameter
from rclpy.task import Future

from nnref.bag import definitions
from nnref.bag.progress import BagProgress, CHECK_PERIOD
from nnref.bag.qos import to_yaml
from nnref.bag.repeats import Repeats
from nnref.bag.writer import (
    BagWriteError,
    BagWriter,
    COMPRESSION,
    stamp_ns,
    valid_time_ns,
)
from nnref.core.schema import check, flat_values, param
from nnref.lockstep.plant import PROGRESS_EVERY
from nnref.lockstep.topics import (
    DEFAULT_RECORDED_TOPICS,
    INTERFACE_TYPES,
    RECORDER_PROGRESS,
    STEP_CLOCK,
)
from nnref.nodes.interface.messages import clock_msg, MESSAGE_TYPES
from nnref.nodes.interface.qos import describe_qos, reliable
from nnref.nodes.runtime.main import run_node
from nnref.nodes.runtime.node import ConfiguredNode
from nnref.nodes.runtime.parameters import ConfigurationError


class RecorderError(ConfigurationError):
    """The recorder cannot start (output exists, bad parameter, unknown type)."""


@dataclass(frozen=True)
class RecorderConfig:
    """What the recorder records, where, and how the file is written."""

    output: str = param('', 'path of the .mcap file to write; empty: nnref_<date>_<time>.mcap '
                        'in the working directory')
    overwrite: bool = param(False, 'replace an existing file at output (otherwise refuse to '
                            'start)')
    topics: tuple = param(DEFAULT_RECORDED_TOPICS, 'topics to record; interface topics have '
                          'known types, others are subscribed once a publisher shows their '
                          'type', item=str)
    queue_depth: int = param(1000, 'keep_last depth of each reliable subscription', low=1,
                             high=100000)
    compression: str = param('zstd', 'chunk compression', choices=tuple(COMPRESSION))
    chunk_size: int = param(256 * 1024, 'uncompressed bytes per chunk', unit='B', low=1024,
                            high=1 << 30)
    flush_period: float = param(1.0, 'wall time between forced chunk writes: at most this '
                                'much is lost on SIGKILL', unit='s', low=0.01, high=3600.0)
    wait_for_topics: tuple = param((), f'subscribe to {STEP_CLOCK} only once each of these '
                                   'recorded topics has a matched publisher', item=str)
    stamp_log_time: bool = param(True, "log time = the message's leading stamp (the sim time "
                                 'of its step); false: the reception time (wall clock)')

    def __post_init__(self):
        """Check the values; raise ValueError with one line naming the problem."""
        check(self)
        if not self.topics:
            raise ValueError('topics is empty: nothing to record')
        for topic in self.topics:
            if not topic or ' ' in topic:
                raise ValueError(f'topics holds an invalid topic name {topic!r}')
        topics = {_absolute(t) for t in self.topics}
        missing = [t for t in self.wait_for_topics if _absolute(t) not in topics]
        if missing:
            raise ValueError(f"wait_for_topics names {', '.join(missing)}, not recorded")
        odd = [t for t in self.wait_for_topics
               if _absolute(t) == STEP_CLOCK or _absolute(t) not in INTERFACE_TYPES]
        if odd:
            raise ValueError(f"wait_for_topics names {', '.join(odd)}: only interface topics "
                             f'other than {STEP_CLOCK}')


def _absolute(topic):
    return topic if topic.startswith('/') else '/' + topic


def _import_message(type_name):
    package, name = definitions.split_type_name(type_name)
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _default_output():
    return os.path.abspath(time.strftime('nnref_%Y%m%d_%H%M%S.mcap'))


class RecorderNode(ConfiguredNode):
    """Record topics to an MCAP file until close() (called by main on Ctrl-C / SIGTERM)."""

    NAME = 'recorder'
    TITLE = 'MCAP recorder (docs/bags.md): the topics, the file and how it is written.'
    OPTIONS = RecorderConfig
    SIM_TIME = False

    def __init__(self, config=None, **node_kwargs):
        """Declare parameters (defaults from ``config``), open the bag and subscribe.

        Keyword arguments (context=, parameter_overrides=, ...) go to rclpy's Node; the
        parameters of ``config`` come before them. Raises RecorderError when the bag cannot be
        opened or a parameter is invalid.
        """
        given = list(node_kwargs.pop('parameter_overrides', None) or [])
        if config is not None:
            names = {p.name for p in given}
            given = [Parameter(name, value=list(v) if isinstance(v, tuple) else v)
                     for name, v in flat_values(config).items()
                     if name not in names and v != ()] + given
        super().__init__(parameter_overrides=given, **node_kwargs)
        self.writer = None
        self.failure = None  # the BagWriteError that stopped the recording, if any
        self.done = Future()  # set when the recording failed: main() then exits 1
        self.bad_stamps = {}  # topic -> messages logged with the reception time instead
        try:
            _, self.config = self.configure()
        except ConfigurationError as error:
            raise RecorderError(str(error)) from None
        output = os.path.abspath(self.config.output or _default_output())
        if os.path.exists(output) and not self.config.overwrite:
            raise RecorderError(
                f'output {output} exists; set overwrite:=true or choose another path')
        self.path = output
        self._qos = reliable(self.config.queue_depth)
        self._types = {}
        self._subscriptions_by_topic = {}
        self._pending = []
        self.repeats = Repeats()
        topics = self._requested = [_absolute(t) for t in self.config.topics]
        waits = [_absolute(t) for t in self.config.wait_for_topics]
        gated = waits and STEP_CLOCK in topics
        for topic in topics:
            type_name = INTERFACE_TYPES.get(topic)
            if type_name is None:
                self._pending.append(topic)
            elif not (gated and topic == STEP_CLOCK):
                self._subscribe(topic, type_name)
        wall = Clock()
        self._flush_timer = self.create_timer(self.config.flush_period, self._flush, clock=wall)
        self._discovery_timer = None
        if self._pending:
            self._discovery_timer = self.create_timer(0.5, self._discover, clock=wall)
        self._progress = None
        if STEP_CLOCK in topics:
            # How far the bag is on every step topic (nnref.bag.progress): a lockstep plant
            # does not run more than its lockstep.recorder_lead steps ahead (a stopped
            # recorder then loses nothing).
            self._progress = self.create_publisher(MESSAGE_TYPES[RECORDER_PROGRESS],
                                                   RECORDER_PROGRESS, reliable(1))
            self._progress_msg = None
            self._progress_stamp = Time()
            self._states_written = 0
            self._bag_progress = BagProgress(waits)
            self._reported = -1
            self.create_timer(CHECK_PERIOD, self._report_progress, clock=wall)
        if gated:
            # The lockstep plant starts once its /joint_states subscribers are there: so it
            # cannot start before this recorder hears every other publisher of the graph.
            self.when_heard({t: self._subscriptions_by_topic[t] for t in waits},
                            self._subscribe_step_clock)
        # The file is opened last: once it exists, the node is complete.
        try:
            self.writer = BagWriter(output, overwrite=self.config.overwrite,
                                    compression=self.config.compression,
                                    chunk_size=self.config.chunk_size)
        except (FileExistsError, OSError, ValueError) as error:
            raise RecorderError(str(error) if isinstance(error, FileExistsError) else
                                f'cannot open output {output}: {error}') from error
        self.get_logger().info(
            f'recording {len(self.config.topics)} topics to {self.path} '
            f'({"sim" if self.config.stamp_log_time else "wall"} time, {self.config.compression})')

    @property
    def counts(self):
        """Messages written per requested topic so far."""
        written = self.writer.counts if self.writer is not None else {}
        return {topic: written.get(topic, 0) for topic in self._requested}

    def _flush(self):
        if self.writer is not None and not self.writer.finished:
            try:
                self.writer.flush()
            except BagWriteError as error:
                self._fail(error)

    def _fail(self, error):
        """Stop recording after a failed write: one error line; main exits 1."""
        self.failure = error
        self.exit_status = 1
        kept = sum(self.writer.counts.values()) - self.writer.lost
        self.get_logger().error(f'{error}; {kept} messages are in the file')
        if not self.done.done():
            self.done.set_result(None)

    def _subscribe_step_clock(self):
        self._subscribe(STEP_CLOCK, INTERFACE_TYPES[STEP_CLOCK])
        self.get_logger().info(f'every topic of wait_for_topics has a publisher: recording '
                               f'{STEP_CLOCK}')

    def _subscribe(self, topic, type_name):
        try:
            msg_type = _import_message(type_name)
            stamped = definitions.first_field_is_stamp(type_name)
        except (definitions.DefinitionError, ImportError, AttributeError) as error:
            raise RecorderError(f'cannot record {topic}: {error}') from error
        self._types[topic] = type_name

        def on_message(data, topic=topic, type_name=type_name, stamped=stamped):
            self._on_message(topic, type_name, stamped, data)

        def on_incompatible(event, topic=topic):
            self.get_logger().warning(
                f'{topic}: a publisher offers an incompatible QoS '
                f'(policy {event.last_policy_kind}); its messages are not recorded')

        self._subscriptions_by_topic[topic] = self.create_subscription(
            msg_type, topic, on_message, self._qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=on_incompatible))

    def _discover(self):
        known = dict(self.get_topic_names_and_types())
        for topic in list(self._pending):
            types = known.get(topic)
            if types:
                self._pending.remove(topic)
                try:
                    self._subscribe(topic, types[0])
                except RecorderError as error:
                    self.get_logger().error(str(error))
        if not self._pending and self._discovery_timer is not None:
            self._discovery_timer.cancel()

    def _open_channel(self, topic, type_name):
        offered = [describe_qos(info.qos_profile)
                   for info in self.get_publishers_info_by_topic(topic)]
        if not offered:
            self.get_logger().warning(f'{topic}: publisher QoS unknown at first message')
        self.writer.add_channel(topic, type_name, to_yaml(offered))

    def _on_message(self, topic, type_name, stamped, data):
        if self.writer is None or self.writer.finished:
            return
        stamp = stamp_ns(data) if stamped else None
        valid = stamp is not None and valid_time_ns(stamp)
        if valid and self.repeats.repeated(topic, stamp, data):
            return
        log_time = stamp if self.config.stamp_log_time else None
        if log_time is not None and not valid:
            self._bad_stamp(topic, log_time)
            log_time = None
        if log_time is None:
            log_time = self.get_clock().now().nanoseconds
        try:
            if not self.writer.has_channel(topic):
                self._open_channel(topic, type_name)
            self.writer.write(topic, data, log_time)
        except BagWriteError as error:
            self._fail(error)
            return
        if self._progress is not None and valid:
            self._bag_progress.written(topic, stamp)
            if topic == STEP_CLOCK:
                self._states_written += 1
                if (self._states_written - 1) % PROGRESS_EVERY == 0:
                    self._report_progress()

    def _report_progress(self):
        """Publish how far the bag is (``BagProgress``) when that moved on; log a topic given up.

        Called every ``PROGRESS_EVERY`` /joint_states written and every ``CHECK_PERIOD`` s.
        """
        given_up = set(self._bag_progress.given_up)
        stamp = self._bag_progress.report(time.monotonic())
        for topic in sorted(self._bag_progress.given_up - given_up):
            self.get_logger().warning(
                f'{topic}: nothing new for {self._bag_progress.give_up:g} s while /joint_states '
                'went on (its publisher gone?): the plant is no longer held back for it')
        if stamp is None or stamp <= self._reported:
            return
        self._reported = stamp
        written = self._progress_stamp
        written.sec, written.nanosec = divmod(stamp, 1_000_000_000)
        self._progress_msg = clock_msg(written, self._progress_msg)
        self._progress.publish(self._progress_msg)

    def _bad_stamp(self, topic, log_time):
        count = self.bad_stamps.get(topic, 0)
        self.bad_stamps[topic] = count + 1
        if not count:
            sec, nanosec = divmod(log_time, 1_000_000_000)
            self.get_logger().warning(
                f'{topic}: stamp {sec}.{nanosec:09d} s is before 1970 (no MCAP log time): '
                'recorded with the reception time as log time, bytes unchanged (counted, '
                'reported at exit)')

    def close(self):
        """Finish the bag (summary, statistics) and log what was written; idempotent."""
        if self.writer is None or self.writer.finished:
            return self.counts
        try:
            self.writer.finish()
        except BagWriteError as error:
            self._fail(error)
            return self.counts
        counts = self.counts
        per_topic = ', '.join(f'{topic} {count}' for topic, count in counts.items())
        bad = ''
        if self.bad_stamps:
            bad = '; logged with the reception time (stamp before 1970): ' + ', '.join(
                f'{topic} {count}' for topic, count in sorted(self.bad_stamps.items()))
        if self.repeats.count:
            bad += (f'; {self.repeats.count} repeats of a step message not written (a step '
                    'the plant published again)')
        self.get_logger().info(
            f'wrote {sum(counts.values())} messages to {self.path}: {per_topic}{bad}')
        return counts

    def shutdown(self):
        """Finish the bag (main() calls it before destroying the node)."""
        self.close()

    def destroy_node(self):
        """Finish the bag, then destroy the node."""
        self.close()
        super().destroy_node()


def main(args=None):
    """Run the recorder until Ctrl-C or SIGTERM.

    Exit 2 with one line when it cannot start (output exists, bad parameter), 1 when a write
    failed (a full disk; logged in one line).
    """
    return run_node(RecorderNode, args, 'MCAP recorder of the nnref topics (rosbag2-style '
                    '.mcap).', until_done=True)


if __name__ == '__main__':
    raise SystemExit(main())
