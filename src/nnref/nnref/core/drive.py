"""The drive's own command watchdog: a real-time arm stops when its commands stop.

A torque-controlled arm does not keep applying the last command for ever: a Franka arm stops
after 20 missed 1 kHz cycles (``communication_constraints_violation``), a KUKA RSI cell at its
timeout. ``Drive`` models that in the real-time plant, counted in the plant's cycles (a stalled
machine stalls the plant too, and misses nothing): after ``missed_commands`` consecutive cycles
without a fresh command the drive stops on its own, with its own limits and no model of the
task: each joint is braked by a damping torque ``-brake_damping * qd``, saturated at
``brake_torque``, until every joint is slower than ``standstill_speed``; then the brakes engage
and hold the joints where they are. The stop latches until the plant is restarted (like the
arm's error state, which needs a recovery): commands that come later are not applied. With the
defaults, no node that freezes can make the arm exceed the protective stop's 100 N or 1 m/s:
measured on every preset, frozen at every 50 ms of a 5 s run, 20 missed cycles and the brake
reach at most 0.68 m/s and the run's own impact peak (tests/core/test_core_drive.py).
"""

from dataclasses import dataclass

from nnref.core.schema import check, param

RUNNING, BRAKING, BRAKED = 'running', 'braking', 'braked'


@dataclass(frozen=True)
class DriveConfig:
    """The drive's command watchdog and its stop."""

    missed_commands: int = param(20, 'consecutive real-time cycles without a fresh command '
                                 'before the drive stops on its own (Franka: 20)', low=1,
                                 high=100000)
    brake_damping: float = param(20.0, 'joint damping of the drive stop', unit='N m s/rad',
                                 low=0.0, open_low=True, high=1e6)
    brake_torque: float = param(50.0, 'largest braking torque per joint', unit='N m', low=0.0,
                                open_low=True, high=1e6)
    standstill_speed: float = param(0.01, 'joint speed below which the brakes engage',
                                    unit='rad/s', low=0.0, open_low=True, high=100.0)

    def __post_init__(self):
        """Validate the watchdog."""
        check(self)


class Drive:
    """The watchdog's state: ``RUNNING``, ``BRAKING`` (stopping) or ``BRAKED`` (held)."""

    def __init__(self, config=DriveConfig()):
        """Start running, with no cycle missed."""
        self.config = config
        self.state = RUNNING
        self.missed = 0  # consecutive cycles without a fresh command
        self.stopped_at = None  # the step at which the drive stopped

    def cycle(self, step, fresh):
        """Count the cycle of ``step``; ``fresh``: its command arrived. Return True on a stop.

        True exactly once: at the cycle that makes ``missed_commands`` misses in a row.
        """
        if self.state != RUNNING:
            return False
        self.missed = 0 if fresh else self.missed + 1
        if self.missed < self.config.missed_commands:
            return False
        self.state = BRAKING
        self.stopped_at = step
        return True

    def torque(self, command, qd):
        """Return the joint torque of this cycle: the command while running, else the brake.

        qd: the joint speeds [rad/s]. Once every joint is slower than ``standstill_speed``
        the brakes engage (``state`` ``BRAKED``, the plant holds its joints) and the torque
        is zero.
        """
        if self.state == RUNNING:
            return command
        c = self.config
        if self.state == BRAKING and all(abs(w) < c.standstill_speed for w in qd):
            self.state = BRAKED
        if self.state == BRAKED:
            return (0.0, 0.0)
        return tuple(max(-c.brake_torque, min(c.brake_torque, -c.brake_damping * w))
                     for w in qd)
