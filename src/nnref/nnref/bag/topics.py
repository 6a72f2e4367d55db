"""The public topic interface of the graph: names and message types."""

CLOCK = '/clock'
JOINT_STATES = '/joint_states'
WRENCH = '/ft_sensor/wrench'
DESIRED_TRAJECTORY = '/desired_trajectory'
REFERENCE_TRAJECTORY = '/controller/reference_trajectory'
TARGET_WRENCH = '/controller/target_wrench'
JOINT_COMMAND = '/controller/joint_command'
CORRECTION = '/compensator/correction'
DIAGNOSTICS = '/diagnostics'

JOINT_NAMES = ('joint1', 'joint2')
"""The plant's joints, in the order of /joint_states and /controller/joint_command."""

INTERFACE_TYPES = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    WRENCH: 'geometry_msgs/msg/WrenchStamped',
    DESIRED_TRAJECTORY: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    REFERENCE_TRAJECTORY: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    TARGET_WRENCH: 'geometry_msgs/msg/WrenchStamped',
    JOINT_COMMAND: 'sensor_msgs/msg/JointState',
    CORRECTION: 'geometry_msgs/msg/Vector3Stamped',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
"""Topic name -> ROS 2 type name ('pkg/msg/Type') of every interface topic."""

DEFAULT_RECORDED_TOPICS = tuple(topic for topic in INTERFACE_TYPES if topic != CLOCK)
"""Topics recorded by default: the interface without /clock (every stamp already is sim time)."""
