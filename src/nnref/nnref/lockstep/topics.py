"""The public topic interface of the graph: names, message types, its nodes, who publishes what.

ROS-free, and free of any import but the standard library (the bag writer and the analysis
read it without rclpy, setup.py reads ``NODE_NAMES`` without importing nnref). ``ENDPOINTS``
is the graph's wiring, written once: the nodes create their publishers and subscriptions from it
(``nnref.nodes.runtime.node``), the launcher derives subscriber counts and remaps from it
(``nnref.lockstep.spec``) and the messaging floor of the benchmark exchanges exactly these
topics (``nnref.bench.messaging_floor``).
"""

from dataclasses import dataclass

CLOCK = '/clock'
JOINT_STATES = '/joint_states'
WRENCH = '/ft_sensor/wrench'
DESIRED_TRAJECTORY = '/desired_trajectory'
REFERENCE_TRAJECTORY = '/controller/reference_trajectory'
TARGET_WRENCH = '/controller/target_wrench'
JOINT_COMMAND = '/controller/joint_command'
CORRECTION = '/compensator/correction'
DIAGNOSTICS = '/diagnostics'
RECORDER_PROGRESS = '/recorder/progress'

REPLAY_DEPTH = 100
"""Keep-last depth of every step topic's publishers (reliable, volatile): after an outage a
publisher replays at most this many steps to a subscriber that was cut off. A lockstep node
keeps all it receives (a foreign flood on an input cannot push the plant's sample of a step out
of its queue); a real-time one the newest ``REPLAY_DEPTH``."""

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
    RECORDER_PROGRESS: 'rosgraph_msgs/msg/Clock',
}
"""Topic name -> ROS 2 type name ('pkg/msg/Type') of every interface topic."""

DEFAULT_RECORDED_TOPICS = tuple(topic for topic in INTERFACE_TYPES
                                if topic not in (CLOCK, RECORDER_PROGRESS))
"""Topics recorded by default: the interface without /clock (every stamp already is sim time)
and without the recorder's own progress."""


PLANT, CONTROLLER, TRAJECTORY, COMPENSATOR, RECORDER = (
    'plant', 'controller', 'trajectory', 'compensator', 'recorder')
NODE_NAMES = (RECORDER, CONTROLLER, COMPENSATOR, TRAJECTORY, PLANT)
"""Every node of the graph (node name = executable name = ``nnref.nodes.<name>_node``), in the
order the scripts start them: the plant last, it waits for the others. The one list of them:
setup.py, the graph spec, the generated config files and docker/compose.yaml derive theirs."""
GRAPH_PROBE = 'graph_probe'
"""The in-process graph's probe (``nnref.nodes.graph.in_process``): a /joint_states subscriber."""
TIMING_PROBE = 'bench_timing_probe'
"""The bench's timing probe (``nnref.bench.timing_probe``): a /joint_states subscriber."""


@dataclass(frozen=True)
class Endpoints:
    """The step topics of one graph node: what it subscribes to and what it publishes.

    ``publishes`` is in the order the node publishes them within a step. Every graph node also
    publishes /diagnostics; the compensator also reads /clock (validated, not as ROS time).
    """

    subscribes: tuple
    publishes: tuple


ENDPOINTS = {
    PLANT: Endpoints(subscribes=(JOINT_COMMAND,), publishes=(CLOCK, JOINT_STATES, WRENCH)),
    TRAJECTORY: Endpoints(subscribes=(JOINT_STATES,),
                          publishes=(TARGET_WRENCH, DESIRED_TRAJECTORY)),
    COMPENSATOR: Endpoints(subscribes=(JOINT_STATES, WRENCH, DESIRED_TRAJECTORY, TARGET_WRENCH),
                           publishes=(CORRECTION, REFERENCE_TRAJECTORY)),
    CONTROLLER: Endpoints(subscribes=(JOINT_STATES, WRENCH, REFERENCE_TRAJECTORY, TARGET_WRENCH),
                          publishes=(JOINT_COMMAND,)),
}
"""The lockstep graph's nodes in the order they act within a step, with their step topics."""

STEP_CLOCK = JOINT_STATES
"""The topic that starts a step: the plant publishes step k, every node answers it."""
