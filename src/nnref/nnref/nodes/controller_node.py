"""The sealed impedance controller node.

Its inputs are only its sensors (/joint_states, /ft_sensor/wrench), its reference trajectory
(/controller/reference_trajectory) and its target wrench (/controller/target_wrench); its
outputs are /controller/joint_command and /diagnostics. It has no hook for compensation.
"""

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from nnref.core.controller import ImpedanceController
from nnref.nodes.base import NnrefNode, WARN
from nnref.nodes.controller_params import controller_config, CONTROLLER_PARAMS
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


class ControllerNode(NnrefNode):
    """Computes tau_k from the sensors and the reference of step k (eqs. 8-10).

    Lockstep: waits until the joint state, the wrench, the reference and the target wrench
    stamped t_k have all arrived. If the reference or target of step k is missing for
    ``lockstep.reference_timeout`` wall seconds, the last valid one is held.
    Realtime: computes on every joint state with the latest of everything else.
    """

    def __init__(self, **kwargs):
        """Build the sealed controller from parameters."""
        super().__init__('controller', **kwargs)
        values, self.config = self.configure(CONTROLLER_PARAMS, controller_config)
        self.controller = ImpedanceController(self.config)
        self._timeout = values['lockstep.reference_timeout']
        self._pub = self.create_publisher(JointState, JOINT_COMMAND, STEP_QOS)
        self.create_subscription(JointState, JOINT_STATES, self._on_joint_state, STEP_QOS)
        self.create_subscription(WrenchStamped, WRENCH, self._on_wrench, STEP_QOS)
        self.create_subscription(MultiDOFJointTrajectory, REFERENCE_TRAJECTORY,
                                 self._on_reference, STEP_QOS)
        self.create_subscription(WrenchStamped, TARGET_WRENCH, self._on_target, STEP_QOS)
        self._joint_states, self._wrenches = {}, {}
        self._references, self._targets = {}, {}
        self._last_reference = None
        self._last_target = None
        self._last_command = None
        self._waiting_since = None
        if self.lockstep:
            self.wall_timer(0.002, self._check_timeout)

    def _on_joint_state(self, msg):
        k = self.steps.index(msg.header.stamp)
        if len(msg.position) != 2 or len(msg.velocity) != 2:
            self.count('joint_states_rejected')
            return
        self._joint_states[k] = msg
        self._try_step(k)

    def _on_wrench(self, msg):
        k = self.steps.index(msg.header.stamp)
        self._wrenches[k] = msg
        self._try_step(k)

    def _on_reference(self, msg):
        k = self.steps.index(msg.header.stamp)
        try:
            self._references[k] = reference_from_msg(msg)
        except (ValueError, IndexError):
            self.count('references_rejected_malformed')
            return
        self._try_step(k)

    def _on_target(self, msg):
        k = self.steps.index(msg.header.stamp)
        self._targets[k] = msg.wrench.force.x
        self._try_step(k)

    def _try_step(self, k, timed_out=False):
        if not self.lockstep:
            # A real cycle: compute once the sensor data of the newest step is complete,
            # with the latest reference and target, whatever their step.
            js, wr = self._joint_states.get(k), self._wrenches.get(k)
            if js is None or wr is None or k <= self.last_step:
                return
            self._hold_latest()
            if self._last_reference is None or self._last_target is None:
                return
            self._compute(k, js, wr, self._last_reference, self._last_target)
            return
        if k <= self.last_step:
            if k == self.last_step and self._last_command is not None:
                self._pub.publish(self._last_command)  # a re-published step: answer again
                self.count('duplicates_answered')
            return
        js, wr = self._joint_states.get(k), self._wrenches.get(k)
        if js is None or wr is None:
            return
        reference, target = self._references.get(k), self._targets.get(k)
        if reference is None or target is None:
            if self._waiting_since is None:
                self._waiting_since = (k, self.wall_now())
            if not timed_out or self._last_reference is None or self._last_target is None:
                return
            self.count('references_held')
            self.set_fault('reference_late', f'no reference for step {k}: holding the last '
                           'valid one', level=WARN)
            reference = reference or self._last_reference
            target = self._last_target if target is None else target
        else:
            self.clear_fault('reference_late')
        self._compute(k, js, wr, reference, target)

    def _hold_latest(self):
        if self._references:
            self._last_reference = self._references[max(self._references)]
        if self._targets:
            self._last_target = self._targets[max(self._targets)]

    def _compute(self, k, js, wr, reference, target):
        m = measurement_from_msgs(self.steps.time(k), js, wr)
        tau = self.controller.compute(m.q, m.qd, m.force, reference, target)
        if self.controller.saturated:
            self.count('torque_saturations')
        self._last_command = joint_command_msg(js.header.stamp, tau)
        self._pub.publish(self._last_command)
        self._last_reference, self._last_target = reference, target
        self.last_step = k
        self._waiting_since = None
        self.count('commands')
        for store in (self._joint_states, self._wrenches, self._references, self._targets):
            for old in [key for key in store if key <= k]:
                del store[old]

    def _check_timeout(self):
        if self._waiting_since is None:
            return
        k, since = self._waiting_since
        if k <= self.last_step:
            self._waiting_since = None
        elif self.wall_now() - since > self._timeout:
            self._try_step(k, timed_out=True)


def main(args=None):
    """Run the sealed controller node."""
    return run_node(ControllerNode, args, 'Sealed Cartesian impedance force controller.')


if __name__ == '__main__':
    raise SystemExit(main())
