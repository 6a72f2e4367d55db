"""The sealed impedance controller node.

Its inputs are only its sensors (/joint_states, /ft_sensor/wrench), its reference trajectory
(/controller/reference_trajectory) and its target wrench (/controller/target_wrench); its
outputs are /controller/joint_command and /diagnostics. It has no hook for compensation.
"""

from dataclasses import dataclass

from nnref.core.controller import ControllerConfig, ImpedanceController
from nnref.core.reference_guard import REJECTION_REASONS
from nnref.core.schema import check, param, section
from nnref.core.supervisor import ControllerSupervisor
from nnref.core.timing import period_param, ReferenceTiming
from nnref.lockstep.controller import ReferenceWait, SENSORS
from nnref.lockstep.topics import (
    JOINT_COMMAND,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.interface.messages import (
    joint_command_msg,
    reference_from_msg,
)
from nnref.nodes.runtime.main import run_node
from nnref.nodes.runtime.node import (
    ERROR,
    NnrefNode,
    sensor_timeout_param,
    timing_param,
    WARN,
)

TIMEOUT_CHECK = 0.002  # s between the checks of the lockstep reference wait


@dataclass(frozen=True)
class ControllerLockstep:
    """How long the controller waits for the reference of a lockstep step."""

    reference_timeout: float = param(15.0, 'waiting for the reference of a step before holding '
                                     'the last valid one (a stalled process or machine does not '
                                     'count; longer than a node stopped for 10 s, which a '
                                     'lockstep run rides out unchanged)', unit='s', low=0.001,
                                     high=3600.0)
    held_reference_timeout: float = param(0.02, 'the wait per step while the previous step was '
                                          'held (short, so the run goes on; long enough for a '
                                          'restarted compensator to answer)', unit='s',
                                          low=0.0, high=60.0)

    def __post_init__(self):
        """Validate the options."""
        check(self)


@dataclass(frozen=True)
class ControllerOptions:
    """The controller node's own options (the sealed law is ``ControllerConfig``)."""

    timing: str = timing_param()
    period: float = period_param()
    lockstep: ControllerLockstep = section(ControllerLockstep, 'lockstep waiting')
    sensor_timeout: float = sensor_timeout_param('sensors lost')

    def __post_init__(self):
        """Validate the options."""
        check(self)


class ControllerNode(NnrefNode):
    """Computes tau_k from the sensors and the reference of step k (eqs. 8-10), protected.

    Every reference is validated on arrival by the ``ControllerSupervisor`` (frame, finite,
    workspace, limits, rate, stamp); rejections are counted by reason in /diagnostics.
    When a step is computed, and when it is computed without its reference (the last valid
    one held), is ``lockstep.controller.ReferenceWait``: in lockstep once the four inputs
    stamped t_k are in, or after ``lockstep.reference_timeout`` s of waiting; in real time on
    every joint state with the latest valid reference and target. After
    ``safety.reference.max_missed_steps`` misses 'reference_lost' latches.
    A protective stop latches when |F_e| exceeds ``safety.stop.force_limit``.
    Both: the latency and age of the references it uses (``ReferenceTiming``, on its own
    steady clock) go to /diagnostics as reference_latency_* and reference_age_* [ms].
    """

    NAME = 'controller'
    TITLE = 'Sealed impedance controller: eq. (10) gains, nominal model, safety limits.'
    CONFIG = ControllerConfig
    OPTIONS = ControllerOptions
    COUNTERS = ('commands',)
    REJECTS = {TARGET_WRENCH: ('future',)}

    def __init__(self, **kwargs):
        """Build the sealed controller and its supervisor from parameters."""
        super().__init__(**kwargs)
        self._timing = ReferenceTiming()  # monitoring only: never changes what is computed
        self.config, options = self.configure()
        self.controller = ImpedanceController(self.config)
        self.supervisor = ControllerSupervisor(self.config, self.controller,
                                               latest=not self.lockstep)
        lockstep = options.lockstep
        self.wait = ReferenceWait(self.lockstep, lockstep.reference_timeout,
                                  lockstep.held_reference_timeout)
        self.watch_sensors(options.sensor_timeout, 'sensors_lost', 'not commanding', ERROR)
        self.join_steps(self._compute, jump=self._restart, required=self.wait.required)
        self.subscribe({JOINT_STATES: self._on_joint_state, WRENCH: self.on_wrench,
                        REFERENCE_TRAJECTORY: self._on_reference,
                        TARGET_WRENCH: self._on_target})
        self._command = None  # the message, built at the first step, then refilled
        self._timed_out = False  # _compute runs after the wait for the reference (_check_wait)
        self._logged_reasons = set()
        if self.lockstep:
            self.wall_timer(TIMEOUT_CHECK, self._check_wait)

    def _on_joint_state(self, msg):
        step = self.sensor_step(msg)
        if step is None:
            return
        k, sample = step
        now = self.wall_now()
        self._timing.sensors(k, now)
        self.join.offer(JOINT_STATES, k, sample)
        self.wait.sensors(k, now, self.last_step)

    def _on_reference(self, msg):
        k = self.step_of(msg.header.stamp)
        try:
            point = reference_from_msg(msg)
        except (ValueError, IndexError):
            reason = self.supervisor.guard.reject('malformed')
        else:
            done = self.last_step
            reason = self.supervisor.offer(k, msg.header.frame_id, point,
                                           k_now=self.join.newest,
                                           k_done=done if done >= 0 else None)
        if reason == 'conflict':
            # A second reference for step k, kept as a fallback: a step waiting for a usable
            # reference (_compute) may take it.
            self.join.retry(k)
        if reason is not None:
            self._reference_rejected(k, reason)
            return
        self._timing.reference(k, self.wall_now())
        self.join.offer(REFERENCE_TRAJECTORY, k, point)

    def _reference_rejected(self, k, reason):
        if reason not in self._logged_reasons:
            self._logged_reasons.add(reason)
            self.get_logger().warning(f'reference stamped step {k} rejected ({reason}); '
                                      'further rejections are counted in /diagnostics')

    def unread(self, topic, k):
        """Judge a sample by its stamp (``NnrefNode.unread``); an old reference is 'stale'."""
        if topic == REFERENCE_TRAJECTORY and self.join.behind(k):
            self._reference_rejected(k, self.supervisor.guard.reject('stale'))
            return True
        return super().unread(topic, k)

    def _on_target(self, msg):
        k = self.step_of(msg.header.stamp)
        force = msg.wrench.force.x
        if not self.supervisor.valid_target(force):
            self.supervisor.counters['targets_rejected'] += 1
            return
        if self.sequence.ahead(k):
            self.reject(TARGET_WRENCH, 'future', k)
            return
        self.join.offer(TARGET_WRENCH, k, force)

    def _compute(self, k, values):
        sup = self.supervisor
        js = values[JOINT_STATES]
        if not self.wait.compute(self._timed_out, sup.ready(),
                                 self.publisher_counts.get(REFERENCE_TRAJECTORY, 0) > 1,
                                 lambda: sup.reference_usable(k, js.q)):
            return
        if self.lockstep:
            target = values[TARGET_WRENCH]
        else:
            latest = self.join.latest(TARGET_WRENCH)
            target = latest[1] if latest is not None else None
        held = sup.guard.held
        tau = sup.step(k, js.q, js.qd, values[WRENCH], target)
        if tau is None:
            return  # no valid reference or target yet: nothing to command
        self._command = joint_command_msg(self.steps.stamp(k), tau, self._command)
        self.join.answer(k, ((self.out[JOINT_COMMAND], self._command),))
        self.wait.answered()
        self.count('commands')
        if sup.guard.held != held:
            self.set_fault('reference_late', f'no valid reference for step {k}: holding the '
                           'last valid one', level=WARN)
        else:
            self.clear_fault('reference_late')
            self._timing.used(sup.guard.last_valid_step, self.wall_now())  # a fresh reference
        for event in sup.events:
            if event == 'lost':
                n = sup.guard.config.max_missed_steps
                self.set_fault('reference_lost', f'no valid reference for {n} steps (at step '
                               f'{k}): holding the last valid one, force regulation '
                               'continues', level=ERROR)
            elif event == 'recovered':
                self.clear_fault('reference_lost')
            elif event == 'stopped':
                stop = sup.stop
                self.set_fault('protective_stop', f'{stop.reason} at step {k}: holding '
                               'position with zero force demand until restart', level=ERROR)

    def _restart(self, k, last):
        """Start over after the sensor time jumped back (a restarted plant); keep any stop."""
        self.set_fault('time_jump', f'sensor time jumped back from step {last} to '
                       f'{k} (plant restarted?): references reset', level=WARN)
        self.supervisor.guard.reset()
        self.clear_fault('reference_lost')
        self.clear_fault('reference_late')
        self.wait.answered()

    def _check_wait(self):
        guard = self.supervisor.guard
        k = self.wait.due(self.wall_now(), self.last_step, guard.missed > 0 or guard.lost)
        if k is not None:
            self._timed_out = True
            try:
                self.join.retry(k, required=SENSORS)
            finally:
                self._timed_out = False

    def publish_diagnostics(self):
        """Publish health, faults and counters, with the reference timing measured so far."""
        self.measurements.update(self._timing.measurements())
        super().publish_diagnostics()

    def shutdown(self):
        """Log the reference timing of the whole run (a recorder may be gone by now)."""
        figures = ' '.join(f'{k}={v:.3f}' for k, v in self._timing.measurements().items())
        self.get_logger().info(f'reference timing: {figures}')

    def core_counters(self):
        """Return the supervisor's counters: references rejected, held, lost; torques, stop."""
        sup = self.supervisor
        rejected = {**dict.fromkeys(REJECTION_REASONS, 0), **sup.guard.rejections}
        counters = {f'references_rejected_{reason}': n for reason, n in rejected.items()}
        counters['references_held'] = sup.guard.held
        counters['references_reused'] = sup.guard.reused
        counters['reference_lost_events'] = sup.guard.lost_events
        counters.update(sup.counters)
        counters['protective_stop'] = int(sup.stop.latched)
        return counters


def main(args=None):
    """Run the sealed controller node."""
    return run_node(ControllerNode, args, 'Sealed Cartesian impedance force controller.')


if __name__ == '__main__':
    raise SystemExit(main())
