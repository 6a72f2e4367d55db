"""The plant node: the simulated robot, its wall and sensors, and the sim clock."""

from dataclasses import dataclass

from rclpy.duration import Duration
from rclpy.qos import qos_check_compatible, QoSCompatibility
from rclpy.task import Future

from nnref.bag.writer import leading_time
from nnref.core.drive import BRAKED, Drive, DriveConfig
from nnref.core.plant import Plant, PlantConfig
from nnref.core.schema import check, param, section
from nnref.core.timing import PeriodErrors
from nnref.lockstep.join import READ_BEHIND
from nnref.lockstep.plant import (
    Cycles,
    HANDSHAKE_MARK,
    READY_MARK,
    RecorderPace,
    Resend,
    Start,
)
from nnref.lockstep.topics import (
    CLOCK,
    JOINT_COMMAND,
    JOINT_STATES,
    RECORDER_PROGRESS,
    REPLAY_DEPTH,
    WRENCH,
)
from nnref.nodes.interface.messages import clock_msg, joint_state_msg, MESSAGE_TYPES, wrench_msg
from nnref.nodes.interface.qos import reliable
from nnref.nodes.runtime.main import run_node
from nnref.nodes.runtime.node import ERROR, HEARD_PATIENCE, NnrefNode, timing_param, WARN
from nnref.nodes.runtime.parameters import ConfigurationError


@dataclass(frozen=True)
class PlantLockstep:
    """How the plant paces a lockstep run."""

    resend_timeout: float = param(5.0, 'waiting for a command before a step is published again '
                                  '(when every subscriber has it, or one joined since; real '
                                  'time: the handshake step 0)', unit='s', low=0.01,
                                  high=3600.0)
    subscribers: tuple = param((), 'the nodes whose /joint_states subscriptions must be matched '
                               'before the first step (by node name)', item=str)
    recorder_lead: int = param(0, "steps the plant may run ahead of the recorder's "
                               '/recorder/progress (0: do not wait for a recorder)', low=0,
                               high=REPLAY_DEPTH)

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
    drive: DriveConfig = section(DriveConfig, "real time: the drive's own command watchdog")
    start_delay: float = param(0.0, 'wall time to wait once the subscribers are there, before '
                               'the first step, so that every other endpoint is matched too',
                               unit='s', low=0.0, high=60.0)
    progress_period: float = param(1.0, 'log the sim time reached every this many sim seconds; '
                                   '0 = never', unit='s', low=0.0, high=1e6)

    def __post_init__(self):
        """Validate the options."""
        check(self)


NO_WAIT = Duration(nanoseconds=0)


RESEND_VERDICTS = {
    'resend': 're-publishing',
    'answering': 'every subscriber has it (catching up?): waiting once more before re-publishing',
    'waiting': 'a subscriber has not taken it yet (stopped?): waiting',
}
"""What the plant reports for each verdict of ``lockstep.plant.Resend`` (command_timeout)."""


class PlantNode(NnrefNode):
    """Publishes /clock, /joint_states and /ft_sensor/wrench; applies /controller/joint_command.

    Lockstep: step k is published, the plant waits for the command stamped t_k, integrates
    and publishes step k + 1. Realtime: a 200 Hz wall timer integrates the latest command,
    whatever arrived, through the drive's own watchdog (``nnref.core.drive``: after
    ``drive.missed_commands`` cycles without a fresh command the drive brakes to a standstill
    and stays stopped). Both start with a handshake: step 0 is published once the subscribers
    are there (``lockstep.plant.Start``) until its command arrives, so the first integrated
    cycle already has a closed loop; a step without a command is published again by the rule
    of ``lockstep.plant.Resend``.
    """

    NAME = 'plant'
    TITLE = 'Plant: the simulated two-link arm, its joint friction, the wall, the F/T sensor.'
    CONFIG = PlantConfig
    OPTIONS = PlantOptions
    COUNTERS = ('steps_published', 'steps_resent', 'commands_ignored', 'commands_rejected',
                'late_cycles', 'missed_commands', 'missed_commands_on_time', 'drive_stops')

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
        self.start = Start(options.lockstep.subscribers, options.start_delay)
        self.resend = Resend(options.lockstep.resend_timeout)
        self.pace = RecorderPace(options.lockstep.recorder_lead)  # the spec sets it in lockstep
        self._progress = None  # the recorder's /recorder/progress, when the plant waits for it
        self._held_since = None  # lockstep: wall time since the next step waits for the recorder
        if self.pace.lead:
            self._progress = self.create_subscription(
                MESSAGE_TYPES[RECORDER_PROGRESS], RECORDER_PROGRESS, self._on_progress,
                reliable(10), raw=True)
        self.drive = Drive(options.drive)
        period = self.config.period
        self._progress_steps = int(round(options.progress_period / period))
        self.done = Future()
        self.subscribe({JOINT_COMMAND: self._on_command})
        self._step_publishers = (self.out[CLOCK], self.out[JOINT_STATES], self.out[WRENCH])
        self._messages = (None, None, None)  # clock, joint state, wrench: built once, refilled
        self._command = (0.0, 0.0)
        self._command_step = -1
        self._started = False
        self._created = self.wall_now()
        self._offered = None  # the QoS of the /joint_states publisher (_offered_qos)
        self._missing_logged = False
        self._ready_logged = False
        self.started_at = None  # wall time [s] (wall_now) of the first published step
        self.period_errors = None
        if self.lockstep:
            self.wall_timer(0.005, self._lockstep_watch)
        else:
            self.cycles = Cycles(period)
            self.period_errors = PeriodErrors()
            self.wall_timer(period, self._realtime_tick)

    def _ready(self):
        """Return True once the plant may take step 0 (``lockstep.plant.Start``).

        The ROS graph names the node of each /joint_states subscription (those a reliable
        publisher can match): asked only once enough of them are matched.
        """
        matched = self.out[JOINT_STATES].get_subscription_count()
        names = []
        own = self._offered_qos()
        if own is not None and matched >= len(self.start.subscribers):
            names = [info.node_name
                     for info in self.get_subscriptions_info_by_topic(JOINT_STATES)
                     if qos_check_compatible(own, info.qos_profile)[0]
                     != QoSCompatibility.ERROR]
        now = self.wall_now()
        ready = self.start.ready(now, names, matched, self.count_publishers(JOINT_COMMAND))
        if self.start.since is not None and not self._ready_logged:
            self._ready_logged = True  # the scripts' moment to set SCHED_FIFO (graph.sh)
            self.get_logger().info(f'{READY_MARK} the subscribers are there, step 0 in '
                                   f'{self.start.delay:g} s')
        missing = self.start.missing(names)
        if (missing and not self._missing_logged
                and now - self._created > HEARD_PATIENCE):
            self._missing_logged = True
            self.get_logger().info('waiting for the /joint_states subscriptions of '
                                   + ', '.join(missing))
        return ready

    def _offered_qos(self):
        """Return the QoS this plant's /joint_states publisher offers, as the graph has it."""
        if self._offered is None:
            for info in self.get_publishers_info_by_topic(JOINT_STATES):
                if (info.node_name, info.node_namespace) == (self.get_name(),
                                                             self.get_namespace()):
                    self._offered = info.qos_profile
        return self._offered

    def _finished(self):
        return self.total_steps > 0 and self.plant.step_index >= self.total_steps

    def _publish_step(self):
        k = self.plant.step_index
        m = self.plant.measure()
        stamp = self.steps.stamp(k)
        clock, js, wrench = self._messages
        self._messages = (clock_msg(stamp, clock), joint_state_msg(stamp, m.q, m.qd, m.effort, js),
                          wrench_msg(stamp, m.force, wrench))
        self.publish_answer(zip(self._step_publishers, self._messages))
        self.resend.published(self.wall_now(), self.out[JOINT_STATES].get_subscription_count())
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
        if self.period_errors is not None:  # real time
            stats = self.period_errors
            self.measurements.update({
                'period_error_p50_ms': stats.percentile(50.0) * 1e3,
                'period_error_p99_ms': stats.percentile(99.0) * 1e3,
                'period_error_max_ms': stats.max * 1e3})
        super().publish_diagnostics()

    # --- lockstep ------------------------------------------------------------------------

    def _acknowledged(self):
        """Return True when every subscriber acknowledged what the plant published."""
        return all(p.wait_for_all_acked(NO_WAIT) for p in self._step_publishers)

    def _check_resend(self):
        """Publish the current step again when the rule of ``Resend`` says so; report."""
        verdict = self.resend.check(self.wall_now(), self._acknowledged,
                                    self.out[JOINT_STATES].get_subscription_count())
        if verdict is None:
            return
        k, timeout = self.plant.step_index, self.resend.timeout
        if verdict == 'resend':
            self.count('steps_resent')
        self.set_fault('command_timeout', f'no command for step {k} within {timeout} s; '
                       f'{RESEND_VERDICTS[verdict]}', level=WARN)
        if verdict == 'resend':
            self._publish_step()

    def _publish_paced(self):
        """Publish the next step unless the recorder is too far behind (``RecorderPace``)."""
        recording = self._progress is not None and self._progress.get_publisher_count() > 0
        if self.pace.may_publish(self.plant.step_index, recording):
            self._held_since = None
            self.clear_fault('recorder_behind')
            self._publish_step()
        elif self._held_since is None:
            self._held_since = self.wall_now()

    def _on_progress(self, data):
        stamp = leading_time(data)
        if stamp is not None:
            self.pace.progress(self.steps.locate_ns(stamp[0] * 1_000_000_000 + stamp[1])[0])
            if self._held_since is not None:
                self._publish_paced()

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
        if self._held_since is None:
            self._check_resend()
            return
        self._publish_paced()  # the recorder may be gone
        if self._held_since is not None and self.wall_now() - self._held_since > HEARD_PATIENCE:
            self.set_fault('recorder_behind', f'step {self.plant.step_index} waits for the '
                           f'recorder, which has written step {self.pace.written} (stopped?)',
                           level=WARN)

    def unread(self, topic, k):
        """Judge a command by its stamp: one for a step long past is ignored unread.

        (Lockstep takes only the command of the current step; real time the newest, but not
        one ``READ_BEHIND`` steps old: a controller catching up on a backlog.)
        """
        if k < self.plant.step_index - READ_BEHIND:
            self.count('commands_ignored')
            return True
        return False

    def _on_command(self, msg):
        k = self.step_of(msg.header.stamp)
        if self.lockstep:
            if not self._started or k != self.plant.step_index or self.done.done():
                self.count('commands_ignored')
                return
            self.clear_fault('command_timeout')
            self.plant.step(self._checked(msg))
            self.resend.stop()
            if self._finished():
                self._finish()
            else:
                self._publish_paced()
        else:
            self._command = self._checked(msg)
            self._command_step = k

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
                self.get_logger().info(f'{HANDSHAKE_MARK} step 0 published, '
                                       'waiting for its command')
                self.started_at = self.wall_now()
                self._publish_step()
            return
        now = self.wall_now()
        k = self.plant.step_index
        if self.cycles.last_tick is None:
            if self._command_step != 0:  # handshake: the loop has not answered step 0 yet
                self._check_resend()
                return
            self.resend.stop()
            self.get_logger().info(f'starting: {self.total_steps} steps at '
                                   f'{1.0 / self.config.period:.0f} Hz wall clock')
        error, late, missed, on_time = self.cycles.tick(now, k, self._command_step)
        if error is not None:
            self.period_errors.add(error)
        for counter, happened in (('late_cycles', late), ('missed_commands', missed),
                                  ('missed_commands_on_time', on_time)):
            if happened:
                self.count(counter)
        self._drive(k, missed)
        if self._finished():
            self._finish()
            return
        self._publish_step()

    def _drive(self, k, missed):
        """Integrate cycle k through the drive (``nnref.core.drive``): it stops on its own."""
        drive = self.drive
        if drive.cycle(k, not missed):
            self.count('drive_stops')
            self.set_fault('drive_stop', f'no command for {drive.config.missed_commands} cycles '
                           f'(step {k}): the drive brakes to a standstill and stays stopped '
                           'until the plant is restarted', level=ERROR)
        tau = drive.torque(self._command, self.plant.state[2:])
        if drive.state == BRAKED:
            self.plant.hold()
        else:
            self.plant.step(tau)


def main(args=None):
    """Run the plant node until its duration is reached or it is stopped."""
    return run_node(PlantNode, args, 'Two-link arm, wall and F/T sensor (sim clock).',
                    until_done=True)


if __name__ == '__main__':
    raise SystemExit(main())
