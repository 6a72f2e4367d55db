"""The sealed impedance controller node.

Its inputs are only its sensors (/joint_states, /ft_sensor/wrench), its reference trajectory
(/controller/reference_trajectory) and its target wrench (/controller/target_wrench); its
outputs are /controller/joint_command and /diagnostics. It has no hook for compensation.
"""

from dataclasses import dataclass
import time

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from nnref.core.controller import ControllerConfig, ImpedanceController
from nnref.core.schema import check, param, section
from nnref.core.supervisor import ControllerSupervisor
from nnref.core.timing import period_param, ReferenceTiming
from nnref.nodes.base import ERROR, NnrefNode, timing_param, WARN
from nnref.nodes.interface import (
    JOINT_COMMAND,
    joint_command_msg,
    JOINT_STATES,
    measurement_from_msgs,
    reference_from_msg,
    REFERENCE_TRAJECTORY,
    STEP_QOS,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.launching import run_node

WAIT_CREDIT = 0.02  # s of waiting one lockstep timeout check may count (its period: 2 ms)


@dataclass(frozen=True)
class ControllerLockstep:
    """How long the controller waits for the reference of a lockstep step."""

    reference_timeout: float = param(0.5, 'wall time to wait for the reference of a step before '
                                     'holding the last valid one (a stalled process or machine '
                                     'does not count)', unit='s', low=0.001, high=60.0)
    lost_reference_timeout: float = param(0.02, 'the wait per step while the reference is lost '
                                          '(short, so the run goes on; long enough for a '
                                          'restarted compensator to answer)', unit='s', low=0.0,
                                          high=60.0)

    def __post_init__(self):
        """Validate the options."""
        check(self)


@dataclass(frozen=True)
class ControllerOptions:
    """The controller node's own options (the sealed law is ``ControllerConfig``)."""

    timing: str = timing_param()
    period: float = period_param()
    lockstep: ControllerLockstep = section(ControllerLockstep, 'lockstep waiting')
    sensor_timeout: float = param(2.0, "wall time without /joint_states before 'sensors lost' "
                                  'is reported', unit='s', low=0.01, high=3600.0)

    def __post_init__(self):
        """Validate the options."""
        check(self)


class ControllerNode(NnrefNode):
    """Computes tau_k from the sensors and the reference of step k (eqs. 8-10), protected.

    Every reference is validated on arrival by the ``ControllerSupervisor`` (frame, finite,
    workspace, limits, rate, stamp); rejections are counted by reason in /diagnostics.
    Lockstep: waits until the joint state, the wrench, the reference and the target wrench
    stamped t_k have all arrived. If the reference or target of step k is missing for
    ``lockstep.reference_timeout`` wall seconds of waiting (``lockstep.lost_reference_timeout``
    once the reference is lost), the last valid one is held; a stall of the process or the
    machine is not waiting (sim time stood still too: each 2 ms check counts at most
    ``WAIT_CREDIT``), so a frozen virtual machine does not make a lockstep run deviate. After
    ``safety.reference.max_missed_steps`` misses 'reference_lost' latches.
    Realtime: computes on every joint state with the latest valid reference and target.
    A protective stop latches when |F_e| exceeds ``safety.stop.force_limit``.
    Both: the latency and age of the references it uses (``ReferenceTiming``, on its own
    steady clock) go to /diagnostics as reference_latency_* and reference_age_* [ms].
    """

    CONFIG = ControllerConfig
    OPTIONS = ControllerOptions

    def __init__(self, **kwargs):
        """Build the sealed controller and its supervisor from parameters."""
        super().__init__('controller', **kwargs)
        self.config, options = self.configure()
        self.controller = ImpedanceController(self.config)
        self.supervisor = ControllerSupervisor(self.config, self.controller,
                                               latest=not self.lockstep)
        self._timeout = options.lockstep.reference_timeout
        self._lost_timeout = options.lockstep.lost_reference_timeout
        self.watch_sensors(options.sensor_timeout, 'sensors_lost', 'not commanding', ERROR)
        self._pub = self.create_publisher(JointState, JOINT_COMMAND, STEP_QOS)
        self.create_subscription(JointState, JOINT_STATES, self._on_joint_state, STEP_QOS)
        self.create_subscription(WrenchStamped, WRENCH, self._on_wrench, STEP_QOS)
        self.create_subscription(MultiDOFJointTrajectory, REFERENCE_TRAJECTORY,
                                 self._on_reference, STEP_QOS)
        self.create_subscription(WrenchStamped, TARGET_WRENCH, self._on_target, STEP_QOS)
        self._joint_states, self._wrenches, self._targets = {}, {}, {}
        self._sensor_step = None
        self._last_command = None
        self._waiting_since = None
        self._logged_reasons = set()
        self._timing = ReferenceTiming()  # monitoring only: never changes what is computed
        if self.lockstep:
            self.wall_timer(0.002, self._check_timeout)

    def _on_joint_state(self, msg):
        k = self.step_of(msg.header.stamp)
        if len(msg.position) != 2 or len(msg.velocity) != 2:
            self.count('joint_states_rejected')
            return
        self.sensors_seen()
        self._timing.sensors(k, time.monotonic())
        self.note_sensor_step(k)
        self.clear_fault('sensors_lost')
        if k < self.last_step:
            self._restart(k)
        self._sensor_step = k if self._sensor_step is None else max(self._sensor_step, k)
        self._joint_states[k] = msg
        self._try_step(k, duplicate=k == self.last_step)

    def _on_wrench(self, msg):
        k = self.step_of(msg.header.stamp)
        self._wrenches[k] = msg
        self._try_step(k)

    def _on_reference(self, msg):
        k = self.step_of(msg.header.stamp)
        try:
            point = reference_from_msg(msg)
        except (ValueError, IndexError):
            reason = self.supervisor.guard.reject('malformed')
        else:
            reason = self.supervisor.offer(
                k, msg.header.frame_id, point, k_now=self._sensor_step,
                k_done=self.last_step if self.last_step >= 0 else None)
        if reason is not None:
            self.count(f'references_rejected_{reason}')
            if reason not in self._logged_reasons:
                self._logged_reasons.add(reason)
                self.get_logger().warning(f'reference stamped step {k} rejected ({reason}); '
                                          'further rejections are counted in /diagnostics')
            return
        self._timing.reference(k, time.monotonic())
        self._try_step(k)

    def _on_target(self, msg):
        k = self.step_of(msg.header.stamp)
        self._targets[k] = msg.wrench.force.x
        self._try_step(k)

    def _try_step(self, k, timed_out=False, duplicate=False):
        if not self.lockstep:
            # A real cycle: compute once the sensor data of the newest step is complete,
            # with the latest valid reference and target, whatever their step.
            js, wr = self._joint_states.get(k), self._wrenches.get(k)
            if js is None or wr is None or k <= self.last_step:
                return
            target = self._targets[max(self._targets)] if self._targets else None
            self._compute(k, js, wr, target)
            return
        if k <= self.last_step:
            # The plant re-published step k: answer once, on the repeated joint state.
            if duplicate and self._last_command is not None:
                self._pub.publish(self._last_command)
                self.count('duplicates_answered')
            return
        js, wr = self._joint_states.get(k), self._wrenches.get(k)
        if js is None or wr is None:
            return
        target = self._targets.get(k)
        if not self.supervisor.guard.has(k) or target is None:
            if self._waiting_since is None:
                self._waiting_since = (k, 0.0, self.wall_now())  # step, waited, last check
            if not timed_out or not self.supervisor.ready():
                return
            if target is None and self.supervisor.last_target is None:
                # No target was ever seen (a publisher matched late at start-up): nothing can
                # be computed, and every check would count a miss of the reference taken.
                return
        self._compute(k, js, wr, target)

    def _compute(self, k, js, wr, target):
        sup = self.supervisor
        held = sup.guard.held
        m = measurement_from_msgs(self.steps.time(k), js, wr)
        tau = sup.step(k, m.q, m.qd, m.force, target)
        if tau is None:
            return  # no valid reference or target yet: nothing to command
        self._last_command = joint_command_msg(js.header.stamp, tau)
        self._pub.publish(self._last_command)
        self.last_step = k
        self._waiting_since = None
        self.count('commands')
        self._sync_counters()
        if sup.guard.held != held:
            self.count('references_held')
            self.set_fault('reference_late', f'no valid reference for step {k}: holding the '
                           'last valid one', level=WARN)
        else:
            self.clear_fault('reference_late')
            self._timing.used(sup.guard.last_valid_step, time.monotonic())  # a fresh reference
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
        for store in (self._joint_states, self._wrenches, self._targets):
            for old in [key for key in store if key < k]:
                del store[old]

    def _restart(self, k):
        """Start over after the sensor time jumped back (a restarted plant); keep any stop."""
        self.count('time_jumps')
        self.set_fault('time_jump', f'sensor time jumped back from step {self.last_step} to '
                       f'{k} (plant restarted?): references reset', level=WARN)
        self._joint_states.clear()
        self._wrenches.clear()
        self._targets.clear()
        self.supervisor.guard.reset()
        self.clear_fault('reference_lost')
        self.clear_fault('reference_late')
        self.last_step = -1
        self._sensor_step = None
        self._last_command = None
        self._waiting_since = None

    def _check_timeout(self):
        if self._waiting_since is None:
            return
        k, waited, checked = self._waiting_since
        if k <= self.last_step:
            self._waiting_since = None
            return
        now = self.wall_now()
        waited += min(now - checked, WAIT_CREDIT)
        self._waiting_since = (k, waited, now)
        timeout = self._lost_timeout if self.supervisor.guard.lost else self._timeout
        if waited > timeout:
            self._try_step(k, timed_out=True)

    def publish_diagnostics(self):
        """Publish health, faults and counters, the supervisor's counters included."""
        self._sync_counters()
        if hasattr(self, '_timing'):
            self.measurements.update(self._timing.measurements())
        super().publish_diagnostics()

    def shutdown(self):
        """Log the reference timing of the whole run (a recorder may be gone by now)."""
        figures = ' '.join(f'{k}={v:.3f}' for k, v in self._timing.measurements().items())
        self.get_logger().info(f'reference timing: {figures}')

    def _sync_counters(self):
        sup = getattr(self, 'supervisor', None)
        if sup is not None:
            for reason, n in sup.guard.rejections.items():
                self.counters[f'references_rejected_{reason}'] = n
            self.counters['references_held'] = sup.guard.held
            self.counters['reference_lost_events'] = sup.guard.lost_events
            self.counters.update(sup.counters)
            self.counters['protective_stop'] = int(sup.stop.latched)


def main(args=None):
    """Run the sealed controller node."""
    return run_node(ControllerNode, args, 'Sealed Cartesian impedance force controller.')


if __name__ == '__main__':
    raise SystemExit(main())
