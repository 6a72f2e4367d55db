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

from nnref.bag.writer import leading_time
from nnref.core.compensator import CompensatorConfig, ReferenceCompensator
from nnref.core.schema import check, param, section
from nnref.lockstep.compensator import LateSteps, PlantClock, RESYNC_STEPS, STALE_STEPS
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
    Steps that come too late are skipped ('late_steps_skipped') and learning pauses after an
    outage ('resyncs'), by ``lockstep.compensator.LateSteps``; the plant's step by its sim
    clock (its own /clock subscription, best effort, depth 1: the newest clock arrives at
    once, nothing is replayed) is ``lockstep.compensator.PlantClock`` (validated: the node
    does not run on ROS time).
    """

    NAME = 'compensator'
    TITLE = "Reference compensator: network, the controller's published gains, training."
    CONFIG = CompensatorConfig
    OPTIONS = CompensatorOptions
    COUNTERS = ('resyncs', 'steps_without_fresh_desired', 'references', 'late_steps_skipped')
    REJECTS = {CLOCK: ('invalid', 'future'),
               DESIRED_TRAJECTORY: ('malformed', 'frame', 'non_finite', 'future'),
               TARGET_WRENCH: ('invalid', 'future')}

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
        self.late = LateSteps(self.lockstep)
        self.clock = PlantClock()
        self.join_steps(self._compute, jump=self._time_jump,
                        required=None if self.lockstep else (JOINT_STATES, WRENCH))
        self.subscribe({JOINT_STATES: self._on_joint_state, WRENCH: self.on_wrench,
                        DESIRED_TRAJECTORY: self._on_desired, TARGET_WRENCH: self._on_target})
        self._phi = self._reference = None  # the messages, built at the first step, refilled
        self.create_subscription(Clock, CLOCK, self._on_clock, CLOCK_QOS, raw=True)
        self.watch_sensors(options.sensor_timeout, 'inputs_lost', 'not publishing', WARN)

    def _on_joint_state(self, msg):
        silent = 'inputs_lost' in self.faults
        step = self.sensor_step(msg)
        if step is None:
            return
        k, sample = step
        if self.late.outage(k, self.last_step, self.sequence.gap is not None, silent):
            self.compensator.pause_learning(RESYNC_STEPS)
            self.count('resyncs')
            self.get_logger().warning(
                f'inputs back at step {k} after an outage (last step {self.last_step}): '
                f'learning paused until {RESYNC_STEPS} steps are answered in time')
        self.join.offer(JOINT_STATES, k, sample)

    def _on_clock(self, data):
        """Take the plant's sim clock, or reject it ('clock_rejected_<reason>', ``PlantClock``).

        Read from the CDR bytes (a Clock is its time: a flood costs no message to build).
        """
        stamp = leading_time(data)
        if stamp is None:
            self.reject(CLOCK, 'invalid', None)
            return
        sec, nanosec = stamp

        def index():
            return self.steps.locate_ns(sec * 1_000_000_000 + nanosec)[0]
        reason = self.clock.offer(sec, nanosec, index, self.join.newest)
        if reason is not None:
            self.reject(CLOCK, reason, None if reason == 'invalid' else index())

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
        elif self.sequence.ahead(k):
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
        elif self.sequence.ahead(k):
            self.reject(TARGET_WRENCH, 'future', k)
        else:
            self.join.offer(TARGET_WRENCH, k, force)

    def _time_jump(self, k, last):
        self.late.reset()  # a new run: none of its steps was skipped
        self.clock.reset()
        self.set_fault('time_jump', f'sensor time jumped back from step {last} to {k} '
                       '(plant restarted?)', level=WARN)

    def _compute(self, k, values):
        skip = self.late.skip(k, self.join.newest, self.clock.step)
        if skip is not None:
            if skip == 'late':
                self.count('late_steps_skipped')
                if self.late.late_pauses_learning:
                    self.compensator.pause_learning(RESYNC_STEPS)
            return
        raw, f_d = values[DESIRED_TRAJECTORY], values[TARGET_WRENCH]
        if not self.lockstep:
            # Sensor data of one step, with the latest desired point and target.
            desired, target = self.join.latest(DESIRED_TRAJECTORY), self.join.latest(TARGET_WRENCH)
            if desired is None or target is None:
                return
            if min(desired[0], target[0]) < k - STALE_STEPS:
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
