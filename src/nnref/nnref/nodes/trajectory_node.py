"""The task node: desired tool trajectory and desired force, one point per control step."""

from dataclasses import dataclass

from nnref.core.schema import check
from nnref.core.timing import period_param
from nnref.core.trajectory import TaskConfig, TaskTrajectory
from nnref.lockstep.topics import DESIRED_TRAJECTORY, JOINT_STATES, TARGET_WRENCH
from nnref.nodes.interface.messages import target_wrench_msg, trajectory_msg
from nnref.nodes.runtime.main import run_node
from nnref.nodes.runtime.node import NnrefNode, timing_param


@dataclass(frozen=True)
class TrajectoryOptions:
    """The task node's own options (the task is ``TaskConfig``, parameters 'task.*')."""

    timing: str = timing_param()
    period: float = period_param()

    def __post_init__(self):
        """Validate the options."""
        check(self)


class TrajectoryNode(NnrefNode):
    """Publishes /controller/target_wrench and /desired_trajectory for every step.

    The step is taken from the stamp of /joint_states (the plant's step k), so the task point
    of step k is stamped t_k, like a motion program interpolating on the controller's cycle.
    """

    NAME = 'trajectory'
    TITLE = 'Task: approach the wall, press with F_d, follow a sinusoid in y.'
    CONFIG = TaskConfig
    OPTIONS = TrajectoryOptions
    PREFIX = 'task.'
    COUNTERS = ('points',)

    def __init__(self, **kwargs):
        """Build the task from parameters."""
        super().__init__(**kwargs)
        self.config, _ = self.configure()
        self.task = TaskTrajectory(self.config)
        self.join_steps(self._compute)
        self.subscribe({JOINT_STATES: self._on_joint_state})
        self._target = self._point = None  # the messages, built at the first step, then refilled

    def _on_joint_state(self, msg):
        step = self.sensor_step(msg)
        if step is not None:
            self.join.offer(JOINT_STATES, step[0], step[1])

    def _compute(self, k, values):
        t = self.steps.time(k)
        stamp = self.steps.stamp(k)
        self._target = target_wrench_msg(stamp, self.task.desired_force(t), self._target)
        self._point = trajectory_msg(stamp, self.task.sample(t), self._point)
        self.count('points')
        self.join.answer(k, ((self.out[TARGET_WRENCH], self._target),
                             (self.out[DESIRED_TRAJECTORY], self._point)))


def main(args=None):
    """Run the task node."""
    return run_node(TrajectoryNode, args, 'Desired tool trajectory and desired force.')


if __name__ == '__main__':
    raise SystemExit(main())
