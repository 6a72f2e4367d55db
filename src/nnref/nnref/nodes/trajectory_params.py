"""Parameters of the task node and their mapping onto TaskConfig.

Defaults come from the core dataclasses, so ROS defaults and ROS-free defaults cannot drift
apart; ``config/*.yaml`` repeats them for users to edit.
"""

from nnref.core.trajectory import TaskConfig
from nnref.nodes.common_params import timing_params
from nnref.nodes.parameters import Param

_task = TaskConfig()

TRAJECTORY_PARAMS = timing_params() + [
    Param('task.start', tuple(_task.start), 'tool position the task starts from [m]',
          low=-10.0, high=10.0, length=2),
    Param('task.environment_estimate', _task.environment_estimate,
          "X'_e: estimated wall position, placed inside the wall [m]", low=-10.0, high=10.0),
    Param('task.approach_duration', _task.approach_duration, 'approach time [s]', low=1e-3,
          high=1e3),
    Param('task.amplitude', _task.amplitude, 'y sinusoid amplitude [m]', low=0.0, high=1.0),
    Param('task.period', _task.period, 'y sinusoid period [s]', low=1e-3, high=1e4),
    Param('task.desired_force', _task.desired_force, 'F_d along x [N]', low=0.0, high=1e4),
]


def task_config(v):
    """Build a TaskConfig from the values of TRAJECTORY_PARAMS."""
    return TaskConfig(start=v['task.start'], environment_estimate=v['task.environment_estimate'],
                      approach_duration=v['task.approach_duration'],
                      amplitude=v['task.amplitude'], period=v['task.period'],
                      desired_force=v['task.desired_force'])
