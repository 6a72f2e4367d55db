"""The recorder as a separate process: SIGTERM / SIGINT finalize the bag, SIGKILL leaves chunks."""

import os
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
import pytest

SRC = os.path.join(os.path.dirname(__file__), '..', '..', 'src', 'nnref')
N_MESSAGES = 50


def _env():
    env = dict(os.environ)  # ROS_DOMAIN_ID set by conftest; AMENT_PREFIX_PATH as given
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [os.path.abspath(SRC),
                                                      env.get('PYTHONPATH')]))
    env['PYTHONUNBUFFERED'] = '1'
    return env


def _start(path, *extra):
    return subprocess.Popen(
        [sys.executable, '-m', 'nnref.nodes.recorder_node', '--ros-args',
         '-p', f'output:={path}', '-p', 'topics:=[/ft_sensor/wrench]',
         '-p', 'flush_period:=0.1', *extra],
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _publish(ros_context, process, count, repeat=1):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node = Node('test_wrench_source', context=ros_context)
    try:
        publisher = node.create_publisher(
            WrenchStamped, '/ft_sensor/wrench',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() < 1:
            assert process.poll() is None, process.communicate()[1]
            assert time.monotonic() < deadline, 'recorder never subscribed'
            time.sleep(0.05)
        for k in range(count):
            msg = WrenchStamped()
            msg.header.stamp.nanosec = 5_000_000 * k
            msg.wrench.force.x = float(k)
            for _ in range(repeat):
                publisher.publish(msg)
                time.sleep(0.001)
        time.sleep(0.5)  # delivery, then at least one flush period
    finally:
        node.destroy_node()


def _stop(process, signum):
    process.send_signal(signum)
    try:
        _, err = process.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail('recorder did not exit after the signal')
    return process.returncode, err


def test_a_step_published_again_is_written_once(ros_context, tmp_path):
    """Every step message sent twice, identically (a re-published step): written once, counted."""
    path = tmp_path / 'repeats.mcap'
    process = _start(path)
    _publish(ros_context, process, N_MESSAGES, repeat=2)
    code, err = _stop(process, signal.SIGINT)
    assert code == 0 and 'Traceback' not in err, err
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == {'/ft_sensor/wrench': N_MESSAGES}, counts
    assert f'{N_MESSAGES} repeats of a step message not written' in err, err


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_signal_finalizes_bag(ros_context, tmp_path, signum):
    """SIGTERM and Ctrl-C end the recorder with a complete file (summary, statistics)."""
    path = tmp_path / 'term.mcap'
    process = _start(path)
    try:
        _publish(ros_context, process, N_MESSAGES)
        code, err = _stop(process, signum)
    finally:
        if process.poll() is None:
            process.kill()
    assert code == 0, err
    assert f'wrote {N_MESSAGES} messages to {path}: /ft_sensor/wrench {N_MESSAGES}' in err
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == N_MESSAGES


def test_sigkill_leaves_readable_chunks(ros_context, tmp_path):
    """After SIGKILL the flushed chunks are recovered and the file is reported truncated."""
    from nnref.analysis.reader import read_bag

    path = tmp_path / 'killed.mcap'
    process = _start(path)
    try:
        _publish(ros_context, process, N_MESSAGES)
        process.kill()
        process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    bag = read_bag(path)
    assert bag.truncated
    assert bag.recovered == N_MESSAGES
    values = [m.wrench.force.x for _, m in bag.messages['/ft_sensor/wrench']]
    assert values == [float(k) for k in range(N_MESSAGES)]
    assert bag.truncation_note().startswith(f'truncated: recovered {N_MESSAGES} messages')


def test_existing_output_is_refused(tmp_path):
    """An existing output file: one line on stderr, exit status 2 (a user mistake), file kept."""
    path = tmp_path / 'exists.mcap'
    path.write_bytes(b'keep')
    process = _start(path)
    try:
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('recorder: error: output '), err
    assert 'exists' in lines[0] and 'Traceback' not in err
    assert path.read_bytes() == b'keep'


def test_params_file(ros_context, tmp_path):
    """config/recorder.yaml loads into the recorder process (sim time by default)."""
    config = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'recorder.yaml')
    path = tmp_path / 'from_yaml.mcap'
    process = subprocess.Popen(
        [sys.executable, '-m', 'nnref.nodes.recorder_node', '--ros-args',
         '--params-file', config, '-p', f'output:={path}'],
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30.0
        while not path.exists():
            assert process.poll() is None, process.communicate()[1]
            assert time.monotonic() < deadline
            time.sleep(0.05)
        code, err = _stop(process, signal.SIGTERM)
    finally:
        if process.poll() is None:
            process.kill()
    assert code == 0, err
    assert 'recording 8 topics' in err and '(sim time, zstd)' in err


def test_a_foreign_clock_before_zero_does_not_stop_the_recording(ros_context, tmp_path):
    """A /clock at -100 s from another participant: the recorder records on, exits 0.

    (Before: rclpy's time source of a node on sim time raised 'Seconds value must not be
    negative' and the recorder died with its bag unfinished.)
    """
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    path = tmp_path / 'clock.mcap'
    process = _start(path, '-p', 'topics:=[/ft_sensor/wrench,/clock]')  # /clock recorded too
    node = Node('test_foreign_clock', context=ros_context)
    try:
        clock = node.create_publisher(Clock, '/clock', 10)
        deadline = time.monotonic() + 30.0
        while clock.get_subscription_count() < 1 or not path.exists():
            assert process.poll() is None, process.communicate()[1]
            assert time.monotonic() < deadline, 'the recorder never subscribed to /clock'
            time.sleep(0.05)
        time.sleep(0.5)  # the matched subscription also hears the publisher
        for _ in range(20):
            msg = Clock()
            msg.clock.sec = -100
            clock.publish(msg)
            time.sleep(0.01)
    finally:
        node.destroy_node()
    _publish(ros_context, process, N_MESSAGES)
    code, err = _stop(process, signal.SIGINT)
    assert code == 0 and 'Traceback' not in err, err
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == {'/clock': 20, '/ft_sensor/wrench': N_MESSAGES}, counts
    assert 'before 1970' in err  # logged with the reception time, counted
