"""The plant node: the simulated robot, its wall and sensors, and the sim clock."""

from dataclasses import dataclass

from rclpy.task import Future

from nnref.core.plant import Plant, PlantConfig
from nnref.core.schema import check, param, section
from nnref.core.timing import PeriodErrors
from nnref.lockstep.topics import CLOCK, JOINT_COMMAND, JOINT_STATES, WRENCH
from nnref.nodes.interface.messages import clock_msg, joint_state_msg, wrench_msg
from nnref.nodes.runtime.main import run_node
from nnref.nodes.runtime.node import NnrefNode, timing_param, WARN
from nnref.nodes.runtime.parameters import ConfigurationError


@dataclass(frozen=True)
class PlantLockstep:
    """How the plant paces a lockstep run."""

    resend_timeout: float = param(5.0, 'wall time before a step is re-published when no '
                                  'command arrives (real time: the handshake step 0)', unit='s',
                                  low=0.01, high=3600.0)
    wait_for_subscribers: int = param(1, 'matched /joint_states subscriptions to wait for '
                                      'before the first step', low=0, high=100)

    def __post_init__(self):
        """Validate the options."""
        check(self)


@dataclass(frozen=True)
class PlantOptions:
    """The plant node's own options (the simulated world is ``PlantConfig``)."""

    timing: str = timing_param()
    duration: float = param(5.0, 'sim time to run, then stop; 0 = run until stopped', unit='s',
                            low=0.0, high=1e6)
    lockstep: PlantLockstep = section(PlantLockstep, 'lockstep pacing')
    start_delay: float = param(0.0, 'wall time to wait once the subscribers are there, before '
                               'the first step, so that every other endpoint is matched too',
                               unit='s', low=0.0, high=60.0)
    progress_period: float = param(1.0, 'log the sim time reached every this many sim seconds; '
                                   '0 = never', unit='s', low=0.0, high=1e6)

    def __post_init__(self):
        """Validate the options."""
        check(self)


class PlantNode(NnrefNode):
    """Publishes /clock, /joint_states and /ft_sensor/wrench; applies /controller/joint_command.

    Lockstep: step k is published, the plant waits for the command stamped t_k, integrates
    and publishes step k + 1. A step without a command for ``lockstep.resend_timeout`` wall
    seconds is published again (same stamp; the other nodes answer duplicates idempotently).
    Realtime: a 200 Hz wall timer integrates the latest command, whatever arrived. The clock
    starts with a handshake: step 0 is published (again every ``lockstep.resend_timeout``)
    until its command arrives, so the first integrated cycle already has a closed loop.
    """

    NAME = 'plant'
    CONFIG = PlantConfig
    OPTIONS = PlantOptions
    COUNTERS = ('steps_published', 'steps_resent', 'commands_ignored', 'commands_rejected',
                'late_cycles', 'missed_commands', 'missed_commands_on_time')

    def __init__(self, **kwargs):
        """Build the plant from parameters."""
        super().__init__(**kwargs)
        self.config, options = self.configure()
        try:
            self.plant = Plant(self.config)
        except ValueError as exc:
            raise ConfigurationError(f"parameter 'initial_position': {exc}") from None
        self.total_steps = int(round(options.duration / self.config.period))
        if options.duration > 0.0 and self.total_steps == 0:
            raise ConfigurationError(
                f"parameter 'duration' = {options.duration} is shorter than one period "
                f'({self.config.period} s); 0.0 means run until stopped')
        self._resend_timeout = options.lockstep.resend_timeout
        self._wait_for = options.lockstep.wait_for_subscribers
        self._start_delay = options.start_delay
        self._ready_since = None
        period = self.config.period
        self._progress_steps = int(round(options.progress_period / period))
        self.done = Future()
        self.subscribe({JOINT_COMMAND: self._on_command})
        self._messages = (None, None, None)  # clock, joint state, wrench: built once, refilled
        self._published_at = None
        self._command = (0.0, 0.0)
        self._command_step = -1
        self._started = False
        self.started_at = None  # wall time [s] (wall_now) of the first published step
        if self.lockstep:
            self.wall_timer(0.005, self._lockstep_watch)
        else:
            self._tick_period = self.config.period
            self._last_tick = None
            self._previous_late = False
            self._period_errors = PeriodErrors()
            self.wall_timer(self.config.period, self._realtime_tick)

    def _ready(self):
        if (self.out[JOINT_STATES].get_subscription_count() < self._wait_for
                or self.count_publishers(JOINT_COMMAND) < 1):
            self._ready_since = None
            return False
        if self._ready_since is None:
            self._ready_since = self.wall_now()
        return self.wall_now() - self._ready_since >= self._start_delay

    def _finished(self):
        return self.total_steps > 0 and self.plant.step_index >= self.total_steps

    def _publish_step(self):
        k = self.plant.step_index
        m = self.plant.measure()
        stamp = self.steps.stamp(k)
        clock, js, wrench = self._messages
        self._messages = (clock_msg(stamp, clock), joint_state_msg(stamp, m.q, m.qd, m.effort, js),
                          wrench_msg(stamp, m.force, wrench))
        self.publish_answer(zip((self.out[CLOCK], self.out[JOINT_STATES], self.out[WRENCH]),
                                self._messages))
        self._published_at = self.wall_now()
        self.last_step = k
        self.count('steps_published')
        if self._progress_steps and k and k % self._progress_steps == 0:
            self.get_logger().info(f'sim time {self.steps.time(k):.2f} s')

    def _finish(self):
        if not self.done.done():
            self.get_logger().info(f'finished {self.plant.step_index} steps '
                                   f'(t = {self.plant.time:.3f} s)')
            self.publish_diagnostics()  # the final counters, not those of up to 1 s before
            self.done.set_result(self.plant.step_index)

    def publish_diagnostics(self):
        """Publish health and counters; in real time also the tick period error [ms]."""
        if not self.lockstep:
            stats = self._period_errors
            self.measurements.update({
                'period_error_p50_ms': stats.percentile(50.0) * 1e3,
                'period_error_p99_ms': stats.percentile(99.0) * 1e3,
                'period_error_max_ms': stats.max * 1e3})
        super().publish_diagnostics()

    # --- lockstep ------------------------------------------------------------------------

    def _lockstep_watch(self):
        if self.done.done():
            return
        if not self._started:
            if self._ready():
                self._started = True
                self.get_logger().info(f'starting: {self.total_steps} steps in lockstep')
                self.started_at = self.wall_now()
                self._publish_step()
            return
        if self.wall_now() - self._published_at > self._resend_timeout:
            self.count('steps_resent')
            self.set_fault('command_timeout', f'no command for step {self.plant.step_index} '
                           f'within {self._resend_timeout} s; re-publishing', level=WARN)
            self._publish_step()

    def _on_command(self, msg):
        k = self.step_of(msg.header.stamp)
        if self.lockstep:
            if not self._started or k != self.plant.step_index or self.done.done():
                self.count('commands_ignored')
                return
            self.clear_fault('command_timeout')
            self._apply(msg)
            if self._finished():
                self._finish()
            else:
                self._publish_step()
        else:
            self._command = self._checked(msg)
            self._command_step = k

    def _apply(self, msg):
        self.plant.step(self._checked(msg))

    def _checked(self, msg):
        tau = tuple(msg.effort)
        if len(tau) != 2 or not all(abs(t) < float('inf') for t in tau):
            self.count('commands_rejected')
            self.set_fault('command_rejected', f'malformed or non-finite command {tau!r}: '
                           'zero torque applied', level=WARN)
            return (0.0, 0.0)
        return tau

    # --- realtime ------------------------------------------------------------------------

    def _realtime_tick(self):
        if self.done.done():
            return
        if not self._started:
            self._started = self._ready()
            if self._started:
                self.get_logger().info('handshake: step 0 published, waiting for its command')
                self.started_at = self.wall_now()
                self._publish_step()
            return
        now = self.wall_now()
        if self._last_tick is None:
            if self._command_step != 0:  # handshake: the loop has not answered step 0 yet
                if now - self._published_at > self._resend_timeout:
                    self.count('steps_resent')
                    self._publish_step()
                return
            self.get_logger().info(f'starting: {self.total_steps} steps at '
                                   f'{1.0 / self.config.period:.0f} Hz wall clock')
        else:
            error = now - self._last_tick - self._tick_period
            self._period_errors.add(error)
            late = abs(error) > 1e-3
            if late:
                self.count('late_cycles')
            if self._command_step != self.plant.step_index:
                self.count('missed_commands')
                if not (late or self._previous_late):
                    # The plant itself kept time: the loop, not a stalled machine, was late.
                    self.count('missed_commands_on_time')
            self._previous_late = late
        self.plant.step(self._command)
        self._last_tick = now
        if self._finished():
            self._finish()
            return
        self._publish_step()


def main(args=None):
    """Run the plant node until its duration is reached or it is stopped."""
    return run_node(PlantNode, args, 'Two-link arm, wall and F/T sensor (sim clock).',
                    until_done=True)


if __name__ == '__main__':
    raise SystemExit(main())
