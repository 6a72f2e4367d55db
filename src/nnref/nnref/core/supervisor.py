"""The sealed controller with its protections: reference guard, protective stop, saturation.

``ControllerSupervisor`` is what runs in the controller node and in the core closed loop alike:
it validates references (``nnref.core.reference_guard``), picks the reference of every step
(hold on a miss, 'reference lost' after N misses), validates the desired force, latches the
protective stop on excessive contact force (``nnref.core.protective_stop``) and returns a
torque that is always finite and saturated per joint. With the default limits a normal run is
untouched: the torque is exactly ``ImpedanceController.compute`` of the given reference.
"""

from dataclasses import dataclass
import math

from nnref.core.kernel import kernel
from nnref.core.model import TwoLinkArm
from nnref.core.protective_stop import ProtectiveStop, ProtectiveStopConfig
from nnref.core.reference_guard import ReferenceGuard, ReferenceGuardConfig
from nnref.core.schema import check, param, section
from nnref.core.signals import reference_tuple


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits of the sealed controller (its own configuration, read-only at run time).

    reference: watchdog and validation of the reference; stop: protective stop.
    max_desired_force: a target force above it (or non-finite, or negative) is rejected and
        the last valid target is held [N].
    """

    reference: ReferenceGuardConfig = section(ReferenceGuardConfig, 'reference watchdog')
    stop: ProtectiveStopConfig = section(ProtectiveStopConfig, 'protective stop')
    max_desired_force: float = param(80.0, 'larger (or negative) target forces are rejected',
                                     unit='N', low=1e-3, high=1000.0)

    def __post_init__(self):
        """Validate the target limit."""
        check(self)


@kernel
def saturate(tau1, tau2, limit1, limit2):
    """Return (tau1, tau2) clamped to +-limits per joint [N·m]; a non-finite torque becomes 0."""
    return (min(limit1, max(-limit1, tau1)) if math.isfinite(tau1) else 0.0,
            min(limit2, max(-limit2, tau2)) if math.isfinite(tau2) else 0.0)


@kernel
def valid_target(max_desired_force, desired_force):
    """Return True if ``desired_force`` [N] is finite and within [0, max_desired_force]."""
    return math.isfinite(desired_force) and 0.0 <= desired_force <= max_desired_force


class ControllerSupervisor:
    """Wraps the sealed law: offer() references as they arrive, step() once per cycle."""

    def __init__(self, config, law, latest=False):
        """Protect ``law`` (an ImpedanceController) with the limits of ``config.safety``.

        latest: realtime semantics (use the newest reference of any step).
        """
        safety = config.safety
        self.config = config
        self.law = law
        # The kernel of a step: beside the law (controller.py imports this module).
        from nnref.core.controller import protected_torque
        self._torque = protected_torque
        self.guard = ReferenceGuard(safety.reference, latest=latest)
        self.stop = ProtectiveStop(safety.stop)
        self._kin = TwoLinkArm(config.model.rigid_body)
        self.counters = {'torque_saturations': 0, 'torque_non_finite': 0,
                         'targets_rejected': 0, 'measurements_rejected': 0,
                         'compute_errors': 0,
                         'protective_stop_steps': 0}
        self.last_target = None
        self.reference = None
        self.events = []

    def offer(self, k, frame_id, point, k_now=None, k_done=None):
        """Validate the reference stamped step k; return None or the rejection reason."""
        return self.guard.offer(k, frame_id, point, k_now=k_now, k_done=k_done)

    def valid_target(self, desired_force):
        """Return True if ``desired_force`` [N] is finite and within [0, max_desired_force]."""
        return valid_target(self.config.safety.max_desired_force, desired_force)

    def target(self, desired_force):
        """Return the desired force to use: ``desired_force`` if valid, else the last one."""
        if desired_force is not None:
            if self.valid_target(desired_force):
                self.last_target = desired_force
            else:
                self.counters['targets_rejected'] += 1
        return self.last_target

    def ready(self):
        """Return True once a valid reference and target have been seen."""
        return self.guard.ready()

    def reference_usable(self, k, q):
        """Return True if an accepted reference of step k can be used at joint angles q."""
        try:
            x, y = self._kin.kinematics(q[0], q[1])[:2]
        except (ArithmeticError, ValueError):
            return False
        return self.guard.usable(k, (x, y))

    def step(self, k, q, qd, force, desired_force):
        """Return the torque of step k, or None while no valid reference/target exists yet.

        desired_force: the target of this step (None when it is missing: the last is held).
        ``events`` then lists what changed this step: 'lost', 'recovered', 'stopped'.
        """
        target = self.target(desired_force)
        if not all(math.isfinite(v) for v in (q[0], q[1], qd[0], qd[1])):
            # A corrupt joint state: nothing can be computed from it. Command zero torque for
            # this step; the watchdog does not count it as a reference miss.
            self.counters['measurements_rejected'] += 1
            self.events = []
            return (0.0, 0.0) if self.guard.ready() else None
        try:
            return self._step(k, q, qd, force, target)
        except (ArithmeticError, ValueError):
            # Overflowing joint angles, an exactly singular Jacobian: never crash, never
            # command what cannot be computed.
            self.counters['compute_errors'] += 1
            return (0.0, 0.0)

    def _step(self, k, q, qd, force, target):
        if target is None:
            # No target was ever seen (a publisher matched late at start-up): nothing can be
            # computed, so no reference is taken and no miss counted.
            self.events = []
            return None
        x, y = self._kin.kinematics(q[0], q[1])[:2]
        reference = self.guard.select(k, tool=(x, y))
        self.events = list(self.guard.events)
        if reference is None:
            return None
        self.reference = reference
        stop, law = self.stop, self.law
        hold = stop.hold or (0.0, 0.0)
        (tau1, tau2, in_contact, saturated, latch_now, force_ok, magnitude, speed, hold_x,
         hold_y) = self._torque(law.params, stop.params, stop.latched, hold[0], hold[1], q[0],
                                q[1], qd[0], qd[1], force[0], force[1],
                                reference_tuple(reference), target)
        if latch_now:
            stop.latch(k, force_ok, magnitude, speed, (hold_x, hold_y))
            self.events.append('stopped')
        law.in_contact = in_contact
        if stop.latched:
            self.counters['protective_stop_steps'] += 1
        else:
            law.saturated = saturated
        if saturated:
            self.counters['torque_saturations'] += 1
        tau = (tau1, tau2)
        if not all(math.isfinite(t) for t in tau):  # cannot happen: saturate() replaces them
            self.counters['torque_non_finite'] += 1
            tau = (0.0, 0.0)
        return tau
