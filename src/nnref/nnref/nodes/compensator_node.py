"""The reference-compensation node: ``ros2 run nnref compensator``.

Sits on the desired-trajectory topic in front of the sealed controller, learns online, and
republishes the rewritten trajectory on the controller's reference topic. Nothing else: it
never talks to the controller in any other way.
"""

import dataclasses
from dataclasses import dataclass
import math
import os

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from nnref.core.compensator import CompensatorConfig, ReferenceCompensator
from nnref.core.schema import check, param, section
from nnref.lockstep.topics import (
    CLOCK,
    CORRECTION,
    DESIRED_TRAJECTORY,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.interface.messages import (
    BASE_FRAME,
    correction_msg,
    measurement_from_msgs,
    reference_from_msg,
    trajectory_msg,
)
from nnref.nodes.interface.qos import STEP_QOS
from nnref.nodes.runtime.main import run_node
from nnref.nodes.runtime.node import (
    ERROR,
    NnrefNode,
    sensor_timeout_param,
    timing_param,
    WARN,
)
from nnref.nodes.runtime.parameters import ConfigurationError

CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT)
"""The sim clock as rclpy's time source takes it: the newest at once, nothing replayed."""


@dataclass(frozen=True)
class WeightFiles:
    """Warm start and saving of the network weights."""

    load_path: str = param('', 'warm start: JSON law state (a network: its weights) to load '
                           'at start ("" = none)')
    save_path: str = param('', 'JSON file to save the law state to at exit ("" = none)')

    def __post_init__(self):
        """Validate the options."""
        check(self)


@dataclass(frozen=True)
class CompensatorOptions:
    """The compensator node's own options (the compensator is ``CompensatorConfig``)."""

    timing: str = timing_param()
    weights: WeightFiles = section(WeightFiles, 'weight files')
    sensor_timeout: float = sensor_timeout_param('inputs lost')

    def __post_init__(self):
        """Validate the options."""
        check(self)


FALLBACK_TEXT = {'relearn': 'raw trajectory passed through, then learning again from the '
                            'initial weights',
                 'last_good': 'last good weights in use',
                 'pass_through': 'raw trajectory passed through until restart'}


class CompensatorNode(NnrefNode):
    """Rewrites /desired_trajectory into /controller/reference_trajectory (eq. 10 via phi).

    Lockstep: step k is processed when the joint state, wrench, desired point and target
    wrench stamped t_k are all in. Realtime: on every joint state with the latest of the rest,
    if that is at most ``STALE_STEPS`` old. Without inputs it publishes nothing: it never
    invents a reference. The correction envelope and the divergence guard of the core
    compensator are reported in /diagnostics (counters, 'diverged' fault).
    It never answers a step that comes too late ('late_steps_skipped'): in lockstep one the
    plant has passed (it publishes step k + 1 only once the command of step k was computed,
    so a later reference is never used), in real time one more than ``STALE_STEPS`` behind.
    The plant's newest step is that of the sim clock (its own /clock subscription, best
    effort, depth 1: the newest clock arrives at once, nothing is replayed; validated, as
    the node does not run on ROS time) or of the newest joint state. After an outage the
    publishers replay up to ``STEP_QOS.depth`` old steps, and a lockstep plant runs on while
    the controller holds.
    Inputs coming back after an outage ('inputs_lost', or lost steps: 'resyncs') and, in
    lockstep, every late step pause learning until ``RESYNC_STEPS`` steps were answered in
    time: eq. (25) would judge outputs the controller never used (measured across two hosts:
    learning from the replayed data of a hold drove the corrections to the envelope, the
    controller rejected them and the force swung between 0 and 69 N until the end of the run).
    """

    NAME = 'compensator'
    CONFIG = CompensatorConfig
    OPTIONS = CompensatorOptions
    COUNTERS = ('resyncs', 'steps_without_fresh_desired', 'references', 'late_steps_skipped')
    REJECTS = {CLOCK: ('invalid', 'future'),
               DESIRED_TRAJECTORY: ('malformed', 'frame', 'non_finite', 'future'),
               TARGET_WRENCH: ('invalid', 'future')}

    STALE_STEPS = 10
    RESYNC_STEPS = 10
    CLOCK_LEAD = 2 * STEP_QOS.depth

    def __init__(self, **kwargs):
        """Build the compensator from parameters; load warm-start weights if asked."""
        super().__init__(**kwargs)
        self.config, options = self.configure()
        try:
            self.compensator = ReferenceCompensator(self.config)
        except ValueError as exc:  # the law refuses its configuration (e.g. a policy file)
            raise ConfigurationError(str(exc)) from None
        self._save_path = options.weights.save_path
        save_dir = os.path.dirname(os.path.abspath(self._save_path)) if self._save_path else ''
        if save_dir and not (os.path.isdir(save_dir) and os.access(save_dir, os.W_OK)):
            raise ConfigurationError(f"parameter 'weights.save_path': directory {save_dir} "
                                     'does not exist or is not writable')
        if options.weights.load_path:
            try:
                self.compensator.load_state(options.weights.load_path)
            except ValueError as exc:
                raise ConfigurationError(str(exc)) from None
            self.get_logger().info(f'warm start from {options.weights.load_path}')
        self.join_steps(self._compute, jump=self._time_jump,
                        required=None if self.lockstep else (JOINT_STATES, WRENCH))
        self.subscribe({JOINT_STATES: self._on_joint_state, WRENCH: self.on_wrench,
                        DESIRED_TRAJECTORY: self._on_desired, TARGET_WRENCH: self._on_target})
        self._phi = self._reference = None  # the messages, built at the first step, refilled
        self._skipped = -1  # the newest step skipped as too late
        self._clock_step = -1  # the plant's step by its sim clock (_on_clock)
        self.create_subscription(Clock, CLOCK, self._on_clock, CLOCK_QOS)
        self.watch_sensors(options.sensor_timeout, 'inputs_lost', 'not publishing', WARN)

    def _on_joint_state(self, msg):
        outage = 'inputs_lost' in self.faults
        step = self.sensor_step(msg)
        if step is None:
            return
        k, sample = step
        if (self.sensor_gap or outage) and k > self.last_step >= 0:
            self.compensator.pause_learning(self.RESYNC_STEPS)
            self.count('resyncs')
            self.get_logger().warning(
                f'inputs back at step {k} after an outage (last step {self.last_step}): '
                f'learning paused until {self.RESYNC_STEPS} steps are answered in time')
        self.join.offer(JOINT_STATES, k, sample)

    def _on_clock(self, msg):
        """Take the plant's sim clock: its current step, if it is plausible.

        Rejected ('clock_rejected_<reason>'): a time before 0 or off the nanosecond range
        ('invalid'), and a step more than ``CLOCK_LEAD`` ahead of the newest joint state
        ('future'): after an outage the plant can be at most the publishers' replay depth
        (``STEP_QOS.depth``) ahead of the replayed steps, a far clock is not the plant's.
        """
        t = msg.clock
        if t.sec < 0 or not 0 <= t.nanosec < 1_000_000_000:
            self.reject(CLOCK, 'invalid', None)
            return
        k = self.steps.index(t)
        if k > (self.join.newest or 0) + self.CLOCK_LEAD:
            self.reject(CLOCK, 'future', k)
            return
        self._clock_step = k

    def _on_desired(self, msg):
        k = self.step_of(msg.header.stamp)
        try:
            point = reference_from_msg(msg)
        except (ValueError, IndexError):
            self.reject(DESIRED_TRAJECTORY, 'malformed', k)
            return
        reason = None
        if msg.header.frame_id != BASE_FRAME:
            reason = 'frame'
        elif not all(math.isfinite(v) for v in dataclasses.astuple(point)):
            reason = 'non_finite'
        elif self.input_ahead(k):
            reason = 'future'
        if reason is not None:
            self.reject(DESIRED_TRAJECTORY, reason, k)
            return
        self.join.offer(DESIRED_TRAJECTORY, k, point)

    def _on_target(self, msg):
        k = self.step_of(msg.header.stamp)
        force = msg.wrench.force.x
        if not (math.isfinite(force) and force >= 0.0):
            self.reject(TARGET_WRENCH, 'invalid', k)
        elif self.input_ahead(k):
            self.reject(TARGET_WRENCH, 'future', k)
        else:
            self.join.offer(TARGET_WRENCH, k, force)

    def _time_jump(self, k, last):
        self._skipped = -1  # a new run: none of its steps was skipped
        self.set_fault('time_jump', f'sensor time jumped back from step {last} to {k} '
                       '(plant restarted?)', level=WARN)

    def _compute(self, k, values):
        if self._skip_late(k):
            return
        raw, f_d = values[DESIRED_TRAJECTORY], values[TARGET_WRENCH]
        if not self.lockstep:
            # Sensor data of one step, with the latest desired point and target.
            desired, target = self.join.latest(DESIRED_TRAJECTORY), self.join.latest(TARGET_WRENCH)
            if desired is None or target is None:
                return
            if min(desired[0], target[0]) < k - self.STALE_STEPS:
                self.count('steps_without_fresh_desired')
                return  # the task stopped: do not invent references from an old point
            raw, f_d = desired[1], target[1]
        m = measurement_from_msgs(self.steps.time(k), values[JOINT_STATES], values[WRENCH])
        comp = self.compensator
        tripped = comp.guard.tripped
        reference = comp.step(m, raw, f_d)
        phi_p, phi_f = comp.phi if self.config.mode != 'off' else (0.0, 0.0)
        if comp.guard.tripped and not tripped:
            fallback = self.config.envelope.fallback
            self.set_fault('diverged', f'{comp.guard.reason} at step {k}: learning stopped, '
                           + FALLBACK_TEXT[fallback], level=ERROR)
        elif tripped and not comp.guard.tripped:
            self.clear_fault('diverged')  # 'relearn': learning again from the initial weights
        stamp = self.steps.stamp(k)
        self._phi = correction_msg(stamp, phi_p, phi_f, self._phi)
        self._reference = trajectory_msg(stamp, reference, self._reference)
        self.count('references')
        self.join.answer(k, ((self.out[CORRECTION], self._phi),
                             (self.out[REFERENCE_TRAJECTORY], self._reference)))

    def _skip_late(self, k):
        """Return True when step k comes too late to be answered (counted once per step).

        Lockstep: the plant has passed step k, its command was computed without this
        reference; learning pauses. Real time: k is more than STALE_STEPS behind the plant
        (the controller takes the latest reference, but not one that old).
        """
        if k <= self._skipped:
            return True
        # The newest joint state shows the plant past step k only when it is two steps on:
        # one step ahead may be a foreign sample (the first valid sample of a step wins).
        plant = max(self.join.newest - 1, self._clock_step)
        if k >= plant - (0 if self.lockstep else self.STALE_STEPS):
            return False
        self._skipped = k
        self.count('late_steps_skipped')
        if self.lockstep:
            self.compensator.pause_learning(self.RESYNC_STEPS)
        return True

    def core_counters(self):
        """Return the envelope's and the divergence guard's counters."""
        comp = self.compensator
        return {'corrections_clamped': comp.envelope.clamped,
                'correction_rate_clamped': comp.envelope.rate_clamped,
                'divergence_trips': comp.guard.trip_count}

    def shutdown(self):
        """Save the weights if a save path is configured; exit status 1 if that fails."""
        if self._save_path:
            try:
                self.compensator.save_state(self._save_path)
            except (OSError, ValueError) as exc:
                # One line, and a non-zero exit (scripts/compensator.sh --save passes it on);
                # the save is atomic, so an existing file keeps its previous weights.
                reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
                self.get_logger().error(f'cannot save the law state to {self._save_path}: '
                                        f'{reason}')
                self.exit_status = 1
                return
            self.get_logger().info(f'law state saved to {self._save_path}')


def main(args=None):
    """Run the compensator node."""
    return run_node(CompensatorNode, args, 'Neural reference compensator (rewrites the '
                    'desired trajectory only).')


if __name__ == '__main__':
    raise SystemExit(main())
