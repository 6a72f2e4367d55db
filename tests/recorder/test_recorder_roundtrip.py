"""Record a run published in-process, read it back with rosbags and mcap_ros2."""

import pathlib
import time

from mcap.reader import make_reader
import pytest
from recorder_helpers import assert_same, messages_for_step, STEP_NS, TOPIC_TYPES

N_STEPS = 120


def _spin_until(executor, condition, timeout):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, 'timed out'
        executor.spin_once(timeout_sec=0.05)


def _message_class(type_name):
    import importlib

    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _record(ros_context, executor, path, n_steps, **config_overrides):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from nnref.nodes.recorder_node import RecorderConfig, RecorderNode

    config = RecorderConfig(output=str(path), topics=tuple(TOPIC_TYPES), **config_overrides)
    recorder = RecorderNode(config, context=ros_context)
    source = Node('test_publisher', context=ros_context)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    publishers = {topic: source.create_publisher(_message_class(type_name), topic, qos)
                  for topic, type_name in TOPIC_TYPES.items()}
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        _spin_until(executor, lambda: all(
            p.get_subscription_count() >= 1 and recorder.count_publishers(t) >= 1
            for t, p in publishers.items()), 20.0)
        published = []
        for k in range(n_steps):
            messages = messages_for_step(k)
            for topic, msg in messages.items():
                publishers[topic].publish(msg)
            published.append(messages)
            executor.spin_once(timeout_sec=0.0)
        _spin_until(executor, lambda: all(
            count == n_steps for count in recorder.counts.values()), 30.0)
        counts = recorder.close()
    finally:
        executor.remove_node(source)
        executor.remove_node(recorder)
        source.destroy_node()
        recorder.destroy_node()
    return published, counts


@pytest.fixture
def recorded(ros_context, events_executor, tmp_path):
    """Record N_STEPS steps of every interface topic; return path, published, counts."""
    path = tmp_path / 'run.mcap'
    published, counts = _record(ros_context, events_executor, path, N_STEPS)
    return path, published, counts


def test_summary_counts_schemas_and_metadata(recorded):
    """Summary, statistics, schemas (full definitions) and QoS metadata are rosbag2-like."""
    path, _, counts = recorded
    assert counts == {topic: N_STEPS for topic in TOPIC_TYPES}
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    assert summary is not None and summary.statistics is not None
    by_id = {channel.id: channel for channel in summary.channels.values()}
    stats = {by_id[cid].topic: n
             for cid, n in summary.statistics.channel_message_counts.items()}
    assert stats == {topic: N_STEPS for topic in TOPIC_TYPES}
    assert summary.chunk_indexes and all(
        index.compression == 'zstd' for index in summary.chunk_indexes)
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == 'cdr'
        assert schema.encoding == 'ros2msg'
        assert schema.name == TOPIC_TYPES[channel.topic]
        assert 'offered_qos_profiles' in channel.metadata
        assert 'reliability: reliable' in channel.metadata['offered_qos_profiles']
        # DDS discovery does not carry history/depth: like rosbag2, 'unknown' / 0
        assert 'durability: volatile' in channel.metadata['offered_qos_profiles']
    jointstate = next(s for s in summary.schemas.values() if s.name.endswith('JointState'))
    assert ('=' * 80 + '\nMSG: std_msgs/Header\n').encode() in jointstate.data
    assert b'\nMSG: builtin_interfaces/Time\n' in jointstate.data


def test_rosbags_decodes_every_message(recorded):
    """Every message decodes in rosbags (strict CDR) to the published values."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosReliability
    from rosbags.typesys import get_typestore, Stores

    path, published, _ = recorded
    seen = {topic: 0 for topic in TOPIC_TYPES}
    with AnyReader([pathlib.Path(path)],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection in reader.connections:
            qos = connection.ext.offered_qos_profiles
            assert qos and qos[0].reliability == QosReliability.RELIABLE
        for connection, timestamp, raw in reader.messages():
            k = seen[connection.topic]
            msg = reader.deserialize(raw, connection.msgtype)
            assert_same(published[k][connection.topic], msg, connection.topic)
            assert timestamp == k * STEP_NS  # sim time: log time = header stamp
            seen[connection.topic] += 1
    assert seen == {topic: N_STEPS for topic in TOPIC_TYPES}


def test_mcap_ros2_decodes_every_message(recorded):
    """Every message decodes in mcap_ros2 to the published values."""
    from mcap_ros2.reader import read_ros2_messages

    path, published, _ = recorded
    seen = {topic: 0 for topic in TOPIC_TYPES}
    for message in read_ros2_messages(str(path), log_time_order=False):
        topic = message.channel.topic
        k = seen[topic]
        assert_same(published[k][topic], message.ros_msg, topic)
        assert message.log_time_ns == k * STEP_NS
        seen[topic] += 1
    assert seen == {topic: N_STEPS for topic in TOPIC_TYPES}


def test_effort_only_joint_state_is_exact_cdr(recorded):
    """The command JointState (effort only) is stored without trailing bytes."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    path, published, _ = recorded
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        datas = [m.data for _, c, m in reader.iter_messages(
            topics=['/controller/joint_command'])]
    assert len(datas) == N_STEPS
    for k, data in enumerate(datas):
        # header(4+8+4+1 pad to 4) + 4 empty sequences' lengths + 2 doubles, 8-aligned
        assert deserialize_message(data, JointState).effort.tolist() == [2.0 * k, -3.0 * k]
        assert len(data) == 4 + 8 + 4 + 4 + 4 + 4 + 4 + 4 + 16, len(data)


def test_refuses_to_overwrite(ros_context, tmp_path):
    """An existing file is kept unless overwrite is set."""
    from nnref.nodes.recorder_node import RecorderConfig, RecorderError, RecorderNode

    path = tmp_path / 'exists.mcap'
    path.write_bytes(b'precious')
    with pytest.raises(RecorderError, match='exists'):
        RecorderNode(RecorderConfig(output=str(path)), context=ros_context)
    assert path.read_bytes() == b'precious'
    node = RecorderNode(RecorderConfig(output=str(path), overwrite=True), context=ros_context)
    node.destroy_node()
    with open(path, 'rb') as stream:
        assert make_reader(stream).get_summary() is not None


def test_topic_outside_the_interface(ros_context, events_executor, tmp_path):
    """A topic of unknown type is subscribed once its publisher shows the type."""
    from mcap_ros2.reader import read_ros2_messages
    from rclpy.node import Node
    from std_msgs.msg import String

    from nnref.nodes.recorder_node import RecorderConfig, RecorderNode

    path = tmp_path / 'extra.mcap'
    recorder = RecorderNode(RecorderConfig(output=str(path), topics=('extra_topic',)),
                            context=ros_context)
    source = Node('extra_source', context=ros_context)
    publisher = source.create_publisher(String, '/extra_topic', 10)
    events_executor.add_node(recorder)
    events_executor.add_node(source)
    try:
        _spin_until(events_executor, lambda: publisher.get_subscription_count() >= 1, 20.0)
        for text in ('a', 'b', 'c'):
            publisher.publish(String(data=text))
        _spin_until(events_executor, lambda: recorder.counts == {'/extra_topic': 3}, 20.0)
        recorder.close()
    finally:
        events_executor.remove_node(source)
        events_executor.remove_node(recorder)
        source.destroy_node()
        recorder.destroy_node()
    messages = list(read_ros2_messages(str(path)))
    assert [m.ros_msg.data for m in messages] == ['a', 'b', 'c']
    assert messages[0].schema.name == 'std_msgs/msg/String'


def test_recorder_joins_the_step_clock_only_once_the_graph_is_heard(ros_context,
                                                                    events_executor,
                                                                    tmp_path):
    """With wait_for_topics, /joint_states is subscribed once each topic has a publisher.

    A lockstep plant starts when its /joint_states subscribers are there: so it cannot start
    before the recorder hears every publisher, and the bag loses nothing at the start.
    """
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from nnref.nodes.interface.qos import STEP_QOS
    from nnref.nodes.recorder_node import RecorderConfig, RecorderNode

    command = '/controller/joint_command'
    recorder = RecorderNode(RecorderConfig(output=str(tmp_path / 'gate.mcap'),
                                           topics=('/joint_states', command),
                                           wait_for_topics=(command,)), context=ros_context)
    plant = Node('gate_plant', context=ros_context)
    joint_states = plant.create_publisher(JointState, '/joint_states', STEP_QOS)
    events_executor.add_node(recorder)
    events_executor.add_node(plant)
    try:
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            events_executor.spin_once(timeout_sec=0.05)
            assert joint_states.get_subscription_count() == 0, 'subscribed before the gate'
        controller = plant.create_publisher(JointState, command, STEP_QOS)
        _spin_until(events_executor, lambda: joint_states.get_subscription_count() == 1
                    and controller.get_subscription_count() == 1, 20.0)
        for k in range(5):
            msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0])
            msg.header.stamp.nanosec = STEP_NS * k
            joint_states.publish(msg)
            controller.publish(msg)
        _spin_until(events_executor, lambda: recorder.counts == {'/joint_states': 5,
                                                                 command: 5}, 20.0)
    finally:
        events_executor.remove_node(plant)
        events_executor.remove_node(recorder)
        plant.destroy_node()
        recorder.destroy_node()


def test_recorder_refuses_to_wait_for_a_topic_it_does_not_record(ros_context, tmp_path):
    from rclpy.parameter import Parameter

    from nnref.nodes.recorder_node import RecorderError, RecorderNode

    with pytest.raises(RecorderError, match='wait_for_topics names /elsewhere, not recorded'):
        RecorderNode(context=ros_context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'x.mcap')),
            Parameter('wait_for_topics', value=['/elsewhere'])])
