"""Shared helpers of the recorder tests: known messages per step and value comparison."""

import numpy as np

STEP_NS = 5_000_000
TOPIC_TYPES = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/ft_sensor/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/desired_trajectory': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    '/controller/reference_trajectory': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    '/controller/target_wrench': 'geometry_msgs/msg/WrenchStamped',
    '/controller/joint_command': 'sensor_msgs/msg/JointState',
    '/compensator/correction': 'geometry_msgs/msg/Vector3Stamped',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def _stamp(k):
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(k * STEP_NS, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def _trajectory(k, offset):
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    msg = MultiDOFJointTrajectory()
    msg.header.stamp = _stamp(k)
    msg.header.frame_id = 'base_link'
    msg.joint_names = ['tool']
    transform = Transform()
    transform.translation.x = 0.5 + offset + 1e-4 * k
    transform.translation.y = 0.1 * float(np.sin(0.01 * k))
    velocity = Twist()
    velocity.linear.y = 0.1 * float(np.cos(0.01 * k))
    acceleration = Twist()
    acceleration.linear.y = -0.1 * float(np.sin(0.01 * k))
    msg.points = [MultiDOFJointTrajectoryPoint(
        transforms=[transform], velocities=[velocity], accelerations=[acceleration])]
    return msg


def messages_for_step(k):
    """Return {topic: rclpy message} with known values for control step k."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Vector3Stamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    stamp = _stamp(k)
    joints = JointState(name=['joint1', 'joint2'], position=[0.3 + 1e-3 * k, 1.2 - 1e-3 * k],
                        velocity=[0.01 * k, -0.02 * k], effort=[1.5 * k, -0.5 * k])
    joints.header.stamp = stamp
    command = JointState(effort=[2.0 * k, -3.0 * k])  # only effort: the serialize trap
    command.header.stamp = stamp
    wrench = WrenchStamped()
    wrench.header.stamp = stamp
    wrench.header.frame_id = 'tool0'
    wrench.wrench.force.x = 0.25 * k
    wrench.wrench.torque.z = -0.01 * k
    target = WrenchStamped()
    target.header.stamp = stamp
    target.header.frame_id = 'base_link'
    target.wrench.force.x = 20.0
    correction = Vector3Stamped()
    correction.header.stamp = stamp
    correction.vector.x = 0.001 * k
    correction.vector.y = -0.002 * k
    diagnostics = DiagnosticArray()
    diagnostics.header.stamp = stamp
    diagnostics.status = [DiagnosticStatus(
        level=DiagnosticStatus.WARN if k % 7 == 0 else DiagnosticStatus.OK, name='plant',
        message=f'step {k}', hardware_id='sim',
        values=[KeyValue(key='step', value=str(k))])]
    return {
        '/clock': Clock(clock=stamp),
        '/joint_states': joints,
        '/ft_sensor/wrench': wrench,
        '/desired_trajectory': _trajectory(k, 0.0),
        '/controller/reference_trajectory': _trajectory(k, 0.01),
        '/controller/target_wrench': target,
        '/controller/joint_command': command,
        '/compensator/correction': correction,
        '/diagnostics': diagnostics,
    }


def assert_same(expected, actual, path='msg'):
    """Assert a decoded message (rosbags / mcap_ros2 object) equals an rclpy message."""
    if hasattr(expected, 'get_fields_and_field_types'):
        for field in expected.get_fields_and_field_types():
            assert_same(getattr(expected, field), getattr(actual, field), f'{path}.{field}')
    elif isinstance(expected, bytes):
        value = actual if isinstance(actual, int) else ord(actual)
        assert len(expected) == 1 and value == expected[0], path
    elif isinstance(expected, str):
        assert actual == expected, path
    elif isinstance(expected, (list, tuple, np.ndarray)) or type(expected).__name__ == 'array':
        expected = list(expected)
        actual = list(actual)
        assert len(actual) == len(expected), f'{path}: length {len(actual)} != {len(expected)}'
        for index, (want, got) in enumerate(zip(expected, actual)):
            assert_same(want, got, f'{path}[{index}]')
    else:
        assert actual == expected, f'{path}: {actual!r} != {expected!r}'
