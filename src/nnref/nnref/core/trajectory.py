"""The task: desired tool trajectory and desired force (paper Sec. V-A, Fig. 3)."""

from dataclasses import dataclass
import math

from nnref.core.signals import ReferencePoint


@dataclass(frozen=True)
class TaskConfig:
    """A press-and-slide task: approach the wall in x, follow a sinusoid in y.

    x: the environment-position estimate X'_e (eq. 7), reached from ``start[0]`` with a
       quintic smooth step over ``approach_duration`` and then held. It is placed inside the
       wall (``environment_estimate`` > wall position), so the estimate error
       delta X_e = X'_e - X_e of eq. (7) is positive.
    y: y_d(t) = start[1] + amplitude * sin(2 pi t / period).
    desired_force: F_d along x [N], paper: 20 N.
    """

    start: tuple = (0.48, 0.0)
    environment_estimate: float = 0.505
    approach_duration: float = 0.25
    amplitude: float = 0.05
    period: float = 2.0
    desired_force: float = 20.0

    def __post_init__(self):
        """Validate the task."""
        if not self.approach_duration > 0.0:
            raise ValueError(f'approach_duration must be > 0 s: {self.approach_duration}')
        if not self.period > 0.0:
            raise ValueError(f'period must be > 0 s: {self.period}')
        if not self.desired_force >= 0.0:
            raise ValueError(f'desired_force must be >= 0 N: {self.desired_force}')


class TaskTrajectory:
    """Samples the desired trajectory X_d / X'_e and F_d at any time."""

    def __init__(self, config=TaskConfig()):
        """Store the task configuration."""
        self.config = config
        self._omega = 2.0 * math.pi / config.period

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
        """Return F_d along x [N] at time t."""
        return self.config.desired_force
