"""Recorder node: writes the interface topics as serialized CDR to one rosbag2-style MCAP file.

Subscriptions are raw (exact CDR bytes as received, so strict readers decode every message),
reliable, volatile, keep_last(queue_depth). The channel of a topic is created at its first
message, with the QoS profiles its publishers offer as rosbag2 'offered_qos_profiles' metadata.
In sim-time mode (use_sim_time) the log time of a message is its leading stamp (header.stamp,
or the clock value of /clock); messages without one, and all messages in wall-time mode, are
logged with the node clock at reception.

With ``wait_for_publishers``, /joint_states is subscribed only once every listed topic has a
matched publisher: a lockstep plant waiting for its /joint_states subscribers then takes its
first step only when the recorder hears every node (otherwise a publisher discovered late
loses its first steps from the bag).

Faults (issue 16): a message whose stamp is no valid MCAP log time (before 1970) is recorded
with the reception time as log time, its bytes unchanged, counted per topic and reported once
per topic. A write that fails (a full disk) stops the recording with one error line; the bag is
cut back to its last complete chunk (``nnref.bag.writer.BagWriteError``) and the process exits
1 without a traceback, so the scripts can tell the cell to run on unrecorded.
"""

import importlib
import os
import signal
import sys
import time

import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from nnref.bag import definitions
from nnref.bag.qos import QosDescription, to_yaml
from nnref.bag.topics import INTERFACE_TYPES, JOINT_STATES
from nnref.bag.writer import BagWriteError, BagWriter, stamp_ns, valid_time_ns
from nnref.nodes.launching import parse_cli
from nnref.nodes.recorder_config import declare_recorder_parameters, RecorderConfigError


class RecorderError(RuntimeError):
    """The recorder cannot start (output exists, bad parameter, unknown type)."""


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


def _import_message(type_name):
    package, name = definitions.split_type_name(type_name)
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _default_output():
    return os.path.abspath(time.strftime('nnref_%Y%m%d_%H%M%S.mcap'))


class RecorderNode(Node):
    """Record topics to an MCAP file until close() (called by main on Ctrl-C / SIGTERM)."""

    def __init__(self, config=None, *, node_name='recorder', **node_kwargs):
        """Declare parameters (defaults from config), open the bag and subscribe.

        Keyword arguments (context=, parameter_overrides=, ...) go to rclpy's Node.
        Raises RecorderError when the bag cannot be opened or a parameter is invalid.
        """
        super().__init__(node_name, **node_kwargs)
        try:
            self.config = declare_recorder_parameters(self, config)
        except RecorderConfigError as error:
            raise RecorderError(str(error)) from error
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        output = os.path.abspath(self.config.output or _default_output())
        if os.path.exists(output) and not self.config.overwrite:
            raise RecorderError(
                f'output {output} exists; set overwrite:=true or choose another path')
        self.path = output
        self.writer = None
        self.failure = None  # the BagWriteError that stopped the recording, if any
        self.bad_stamps = {}  # topic -> messages logged with the reception time instead
        self._qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.config.queue_depth,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
        self._types = {}
        self._subscriptions_by_topic = {}
        self._pending = []
        waiting = self.config.wait_for_publishers
        for topic in self.config.topics:
            topic = topic if topic.startswith('/') else '/' + topic
            type_name = INTERFACE_TYPES.get(topic)
            if type_name is None:
                self._pending.append(topic)
            elif not (waiting and topic == JOINT_STATES):
                self._subscribe(topic, type_name)
        self._ready_timer = None
        if waiting and JOINT_STATES in self.config.topics:
            self._ready_timer = self.create_timer(0.05, self._subscribe_when_ready,
                                                  clock=rclpy.clock.Clock())
        self._flush_timer = self.create_timer(self.config.flush_period, self._flush,
                                              clock=rclpy.clock.Clock())
        self._discovery_timer = None
        if self._pending:
            self._discovery_timer = self.create_timer(0.5, self._discover,
                                                      clock=rclpy.clock.Clock())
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
            f'({"sim" if self.sim_time else "wall"} time, {self.config.compression})')

    @property
    def counts(self):
        """Messages written per requested topic so far."""
        written = self.writer.counts if self.writer is not None else {}
        return {topic: written.get(topic, 0) for topic in list(self._types) + self._pending}

    def _flush(self):
        if self.writer is not None and not self.writer.finished:
            try:
                self.writer.flush()
            except BagWriteError as error:
                self._fail(error)

    def _fail(self, error):
        """Stop recording after a failed write: one error line; main exits 1."""
        self.failure = error
        kept = sum(self.writer.counts.values()) - self.writer.lost
        self.get_logger().error(f'{error}; {kept} messages are in the file')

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

    def _subscribe_when_ready(self):
        subs = self._subscriptions_by_topic
        if all(t in subs and subs[t].get_publisher_count() >= 1
               for t in self.config.wait_for_publishers):
            self._ready_timer.cancel()
            self._subscribe(JOINT_STATES, INTERFACE_TYPES[JOINT_STATES])
            self.get_logger().info(f'every awaited topic has a publisher: {JOINT_STATES} '
                                   'subscribed')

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
        log_time = stamp_ns(data) if self.sim_time and stamped else None
        if log_time is not None and not valid_time_ns(log_time):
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
        self.get_logger().info(
            f'wrote {sum(counts.values())} messages to {self.path}: {per_topic}{bad}')
        return counts

    def destroy_node(self):
        """Finish the bag, then destroy the node."""
        self.close()
        super().destroy_node()


_shutdown_requested = False


def _request_shutdown(signum, frame):
    # Only a flag: main's spin_once loop sees it within 0.1 s and its finally finishes the bag.
    # The handler runs between two bytecodes of whatever callback the executor is in; shutting
    # the context down from there could leave the executor stuck (and the bag unfinished).
    global _shutdown_requested
    _shutdown_requested = True


def main(args=None):
    """Run the recorder until Ctrl-C or SIGTERM; exit 1 with one line on a failure.

    Failures: it cannot start (output exists, bad parameter) or a write fails (a full disk).
    """
    args = parse_cli(args, 'MCAP recorder of the nnref topics (rosbag2-style .mcap).')
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _request_shutdown)
    signal.signal(signal.SIGTERM, _request_shutdown)
    node = None
    try:
        node = RecorderNode()
        # EventsExecutor: a fraction of SingleThreadedExecutor's cost per message (it does not
        # rebuild a wait set per callback). Its spin() does not return when the context shuts
        # down (rclpy Jazzy); this bounded spin_once loop does.
        executor = EventsExecutor()
        executor.add_node(node)
        while rclpy.ok() and not _shutdown_requested and node.failure is None:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RecorderError, ParameterException) as error:
        print(f'recorder: error: {error}', file=sys.stderr)
        raise SystemExit(1) from None
    except Exception:  # noqa: B902 - a signal during start-up invalidates the context
        if not _shutdown_requested:
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if node is not None and node.failure is not None:
        raise SystemExit(1)  # the recording failed (logged above)


if __name__ == '__main__':
    main()
