"""The task: desired tool trajectory and desired force (paper Sec. V-A, Fig. 3)."""

from dataclasses import dataclass
import math

from nnref.core.kernel import kernel
from nnref.core.schema import check, param
from nnref.core.signals import ReferencePoint

FORCE_PROFILES = ('constant', 'steps', 'ramp')


@dataclass(frozen=True)
class TaskConfig:
    """A press-and-slide task: approach the wall in x, follow a sinusoid in y, press with F_d.

    x: the environment-position estimate X'_e (eq. 7), reached from ``start[0]`` with a
       quintic smooth step over ``approach_duration`` and then held. It is placed inside the
       wall (``environment_estimate`` > wall position), so the estimate error
       delta X_e = X'_e - X_e of eq. (7) is positive.
    y: y_d(t) = start[1] + amplitude * sin(2 pi frequency t) (centred on the start height).
    F_d(t) along x, by ``force_profile``:
       'constant': F_d = desired_force (paper: 20 N);
       'steps':    F_d = desired_force + force_change during the 1st, 3rd, ... interval of
                   ``force_change_duration`` from ``force_change_time`` on, else desired_force;
       'ramp':     F_d goes linearly from desired_force to desired_force + force_change over
                   [force_change_time, force_change_time + force_change_duration].
    """

    start: tuple = param((0.48, 0.0), 'tool position the task starts from', unit='m',
                         low=-10.0, high=10.0)
    environment_estimate: float = param(0.505, "X'_e: estimated wall position, placed inside "
                                        'the wall', unit='m', low=-10.0, high=10.0)
    approach_duration: float = param(0.25, 'approach time from start to the estimate', unit='s',
                                     low=1e-3, high=1e3)
    amplitude: float = param(0.05, 'amplitude of the y sinusoid', unit='m', low=0.0, high=1.0)
    frequency: float = param(0.5, 'frequency of the y sinusoid', unit='Hz', low=0.0, high=100.0)
    desired_force: float = param(20.0, 'F_d along x', unit='N', low=0.0, high=1e4)
    force_profile: str = param('constant', 'shape of F_d(t)', choices=FORCE_PROFILES)
    force_change: float = param(10.0, "change of F_d of the 'steps' and 'ramp' profiles",
                                unit='N', low=-1e4, high=1e4)
    force_change_time: float = param(2.0, 'when F_d first changes', unit='s', low=0.0,
                                     high=1e6)
    force_change_duration: float = param(1.0, 'length of a step or of the ramp', unit='s',
                                         low=0.0, open_low=True, high=1e6)

    def __post_init__(self):
        """Validate the task."""
        check(self)
        if self.force_profile != 'constant' and self.desired_force + self.force_change < 0.0:
            raise ValueError(f'TaskConfig: desired_force + force_change = '
                             f'{self.desired_force + self.force_change} N is negative')


class TaskTrajectory:
    """Samples the desired trajectory X_d / X'_e and F_d at any time (``task_sample``)."""

    def __init__(self, config=TaskConfig()):
        """Store the task configuration."""
        self.config = config
        self.params = task_params(config)

    def sample(self, t):
        """Return the desired ``ReferencePoint`` at time t [s]."""
        return ReferencePoint(*task_sample(self.params, t))

    def desired_force(self, t):
        """Return F_d along x [N] at time t (see ``TaskConfig`` for the profiles)."""
        return desired_force(self.params, t)


def task_params(c):
    """Return the task's kernel constants (a tuple of floats) of a ``TaskConfig``."""
    x0, y0 = c.start
    return (float(x0), float(y0), float(c.environment_estimate), float(c.approach_duration),
            float(c.amplitude), 2.0 * math.pi * c.frequency, float(c.desired_force),
            float(FORCE_PROFILES.index(c.force_profile)), float(c.force_change),
            float(c.force_change_time), float(c.force_change_duration))


@kernel
def task_sample(p, t):
    """Return the desired reference (x, y, vx, vy, ax, ay) at time t [s] (``TaskConfig``)."""
    x0, y0, estimate, approach, amplitude, w = p[0], p[1], p[2], p[3], p[4], p[5]
    dx = estimate - x0
    tau = min(max(t / approach, 0.0), 1.0)
    inv_t = 1.0 / approach
    s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) * inv_t
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) * inv_t * inv_t
    sin_wt, cos_wt = math.sin(w * t), math.cos(w * t)
    return (x0 + dx * s, y0 + amplitude * sin_wt, dx * ds, amplitude * w * cos_wt, dx * dds,
            -amplitude * w * w * sin_wt)


@kernel
def desired_force(p, t):
    """Return F_d along x [N] at time t (the profiles of ``TaskConfig``)."""
    force, profile, change, change_time, change_duration = p[6], p[7], p[8], p[9], p[10]
    if profile == 0.0 or t < change_time:
        return force
    elapsed = (t - change_time) / change_duration
    if profile == 1.0:
        return force + (change if int(elapsed) % 2 == 0 else 0.0)
    return force + change * min(elapsed, 1.0)
