"""The reference-compensation node: ``ros2 run nnref compensator``.

Sits on the desired-trajectory topic in front of the sealed controller, learns online, and
republishes the rewritten trajectory on the controller's reference topic. Nothing else: it
never talks to the controller in any other way.
"""

from dataclasses import dataclass
import os

from nnref.core.compensator import CompensatorConfig, ReferenceCompensator
from nnref.core.schema import check, param, section
from nnref.nodes.interface.messages import (
    correction_msg,
    measurement_from_msgs,
    reference_from_msg,
    trajectory_msg,
)
from nnref.nodes.interface.topics import (
    CORRECTION,
    DESIRED_TRAJECTORY,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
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


@dataclass(frozen=True)
class WeightFiles:
    """Warm start and saving of the network weights."""

    load_path: str = param('', 'warm start: JSON weights to load at start ("" = none)')
    save_path: str = param('', 'JSON file to save the weights to at exit ("" = none)')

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


class CompensatorNode(NnrefNode):
    """Rewrites /desired_trajectory into /controller/reference_trajectory (eq. 10 via phi).

    Lockstep: step k is processed when the joint state, wrench, desired point and target
    wrench stamped t_k are all in. Realtime: on every joint state with the latest of the rest,
    if that is at most ``STALE_STEPS`` old. Without inputs it publishes nothing: it never
    invents a reference. The correction envelope and the divergence guard of the core
    compensator are reported in /diagnostics (counters, 'diverged' fault).
    """

    NAME = 'compensator'
    CONFIG = CompensatorConfig
    OPTIONS = CompensatorOptions

    STALE_STEPS = 10

    def __init__(self, **kwargs):
        """Build the compensator from parameters; load warm-start weights if asked."""
        super().__init__(**kwargs)
        self.config, options = self.configure()
        self.compensator = ReferenceCompensator(self.config)
        self._save_path = options.weights.save_path
        save_dir = os.path.dirname(os.path.abspath(self._save_path)) if self._save_path else ''
        if save_dir and not (os.path.isdir(save_dir) and os.access(save_dir, os.W_OK)):
            raise ConfigurationError(f"parameter 'weights.save_path': directory {save_dir} "
                                     'does not exist or is not writable')
        if options.weights.load_path:
            try:
                self.compensator.load_weights(options.weights.load_path)
            except ValueError as exc:
                raise ConfigurationError(str(exc)) from None
            self.get_logger().info(f'warm start from {options.weights.load_path}')
        self.join_steps(self._compute, jump=self._time_jump,
                        required=None if self.lockstep else (JOINT_STATES, WRENCH))
        self.subscribe({JOINT_STATES: self._on_joint_state, WRENCH: self._on_wrench,
                        DESIRED_TRAJECTORY: self._on_desired, TARGET_WRENCH: self._on_target})
        self._phi = self._reference = None  # the messages, built at the first step, refilled
        self.watch_sensors(options.sensor_timeout, 'inputs_lost', 'not publishing', WARN)

    def _on_joint_state(self, msg):
        k = self.sensor_step(msg)
        if k is not None:
            self.join.offer(JOINT_STATES, k, msg)

    def _on_wrench(self, msg):
        self.join.offer(WRENCH, self.step_of(msg.header.stamp), msg)

    def _on_desired(self, msg):
        try:
            point = reference_from_msg(msg)
        except (ValueError, IndexError):
            self.count('desired_rejected_malformed')
            return
        self.join.offer(DESIRED_TRAJECTORY, self.step_of(msg.header.stamp), point)

    def _on_target(self, msg):
        self.join.offer(TARGET_WRENCH, self.step_of(msg.header.stamp), msg.wrench.force.x)

    def _time_jump(self, k, last):
        self.set_fault('time_jump', f'sensor time jumped back from step {last} to {k} '
                       '(plant restarted?)', level=WARN)

    def _compute(self, k, values):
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
            self.set_fault('diverged', f'{comp.guard.reason} at step {k}: learning frozen, '
                           + ('last good weights in use' if fallback == 'last_good'
                              else 'raw trajectory passed through'), level=ERROR)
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
        """Save the weights if a save path is configured."""
        if self._save_path:
            try:
                self.compensator.save_weights(self._save_path)
            except OSError as exc:
                self.get_logger().error(f'cannot save weights to {self._save_path}: '
                                        f'{exc.strerror}')
                return
            self.get_logger().info(f'weights saved to {self._save_path}')


def main(args=None):
    """Run the compensator node."""
    return run_node(CompensatorNode, args, 'Neural reference compensator (rewrites the '
                    'desired trajectory only).')


if __name__ == '__main__':
    raise SystemExit(main())
