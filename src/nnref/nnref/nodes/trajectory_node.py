"""The task node: desired tool trajectory and desired force, one point per control step."""

from dataclasses import dataclass

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from nnref.core.schema import check
from nnref.core.timing import period_param
from nnref.core.trajectory import TaskConfig, TaskTrajectory
from nnref.nodes.base import NnrefNode, timing_param
from nnref.nodes.interface import (
    DESIRED_TRAJECTORY,
    JOINT_STATES,
    STEP_QOS,
    TARGET_WRENCH,
    target_wrench_msg,
    trajectory_msg,
)
from nnref.nodes.launching import run_node


@dataclass(frozen=True)
class TrajectoryOptions:
    """The task node's own options (the task is ``TaskConfig``, parameters 'task.*')."""

    timing: str = timing_param()
    period: float = period_param()

    def __post_init__(self):
        """Validate the options."""
        check(self)


class TrajectoryNode(NnrefNode):
    """Publishes /desired_trajectory and /controller/target_wrench for every step.

    The step is taken from the stamp of /joint_states (the plant's step k), so the task point
    of step k is stamped t_k, like a motion program interpolating on the controller's cycle.
    """

    CONFIG = TaskConfig
    OPTIONS = TrajectoryOptions
    PREFIX = 'task.'

    def __init__(self, **kwargs):
        """Build the task from parameters."""
        super().__init__('trajectory', **kwargs)
        self.config, _ = self.configure()
        self.task = TaskTrajectory(self.config)
        self._traj_pub = self.create_publisher(MultiDOFJointTrajectory, DESIRED_TRAJECTORY,
                                               STEP_QOS)
        self._target_pub = self.create_publisher(WrenchStamped, TARGET_WRENCH, STEP_QOS)
        self.create_subscription(JointState, JOINT_STATES, self._on_step, STEP_QOS)
        self._cache = None

    def _on_step(self, msg):
        k = self.step_of(msg.header.stamp)
        self.note_sensor_step(k)
        if k < self.last_step:
            self.count('time_jumps')  # a restarted plant: start the task over
            self.last_step = -1
        if k == self.last_step:
            self.count('duplicates_answered')
        else:
            t = self.steps.time(k)
            stamp = self.steps.stamp(k)
            self._cache = (trajectory_msg(stamp, self.task.sample(t)),
                           target_wrench_msg(stamp, self.task.desired_force(t)))
            self.last_step = k
            self.count('points')
        self._target_pub.publish(self._cache[1])
        self._traj_pub.publish(self._cache[0])


def main(args=None):
    """Run the task node."""
    return run_node(TrajectoryNode, args, 'Desired tool trajectory and desired force.')


if __name__ == '__main__':
    raise SystemExit(main())
