"""The task: desired tool trajectory and desired force (paper Sec. V-A, Fig. 3)."""

from dataclasses import dataclass
import math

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
    """Samples the desired trajectory X_d / X'_e and F_d at any time."""

    def __init__(self, config=TaskConfig()):
        """Store the task configuration."""
        self.config = config
        self._omega = 2.0 * math.pi * config.frequency

    def sample(self, t):
        """Return the desired ``ReferencePoint`` at time t [s]."""
        c = self.config
        x0, y0 = c.start
        dx = c.environment_estimate - x0
        tau = min(max(t / c.approach_duration, 0.0), 1.0)
        inv_t = 1.0 / c.approach_duration
        s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) * inv_t
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) * inv_t * inv_t
        w = self._omega
        sin_wt, cos_wt = math.sin(w * t), math.cos(w * t)
        return ReferencePoint(
            x=x0 + dx * s, y=y0 + c.amplitude * sin_wt,
            vx=dx * ds, vy=c.amplitude * w * cos_wt,
            ax=dx * dds, ay=-c.amplitude * w * w * sin_wt)

    def desired_force(self, t):
        """Return F_d along x [N] at time t (see ``TaskConfig`` for the profiles)."""
        c = self.config
        if c.force_profile == 'constant' or t < c.force_change_time:
            return c.desired_force
        elapsed = (t - c.force_change_time) / c.force_change_duration
        if c.force_profile == 'steps':
            return c.desired_force + (c.force_change if int(elapsed) % 2 == 0 else 0.0)
        return c.desired_force + c.force_change * min(elapsed, 1.0)
