"""The reference-compensation node: ``ros2 run nnref compensator``.

Sits on the desired-trajectory topic in front of the sealed controller, learns online, and
republishes the rewritten trajectory on the controller's reference topic. Nothing else: it
never talks to the controller in any other way.
"""

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from nnref.core.compensator import ReferenceCompensator
from nnref.nodes.base import NnrefNode
from nnref.nodes.compensator_params import compensator_config, COMPENSATOR_PARAMS
from nnref.nodes.interface import (
    CORRECTION,
    correction_msg,
    DESIRED_TRAJECTORY,
    JOINT_STATES,
    measurement_from_msgs,
    reference_from_msg,
    REFERENCE_TRAJECTORY,
    STEP_QOS,
    TARGET_WRENCH,
    trajectory_msg,
    WRENCH,
)
from nnref.nodes.launching import run_node
from nnref.nodes.parameters import ConfigurationError


class CompensatorNode(NnrefNode):
    """Rewrites /desired_trajectory into /controller/reference_trajectory (eq. 10 via phi).

    Lockstep: step k is processed when the joint state, wrench, desired point and target
    wrench stamped t_k are all in. Realtime: on every joint state with the latest of the rest.
    """

    def __init__(self, **kwargs):
        """Build the compensator from parameters; load warm-start weights if asked."""
        super().__init__('compensator', **kwargs)
        values, self.config = self.configure(COMPENSATOR_PARAMS, compensator_config)
        self.compensator = ReferenceCompensator(self.config)
        self._save_path = values['weights.save_path']
        if values['weights.load_path']:
            try:
                self.compensator.load_weights(values['weights.load_path'])
            except ValueError as exc:
                raise ConfigurationError(str(exc)) from None
            self.get_logger().info(f"warm start from {values['weights.load_path']}")
        self._ref_pub = self.create_publisher(MultiDOFJointTrajectory, REFERENCE_TRAJECTORY,
                                              STEP_QOS)
        self._phi_pub = self.create_publisher(Vector3Stamped, CORRECTION, STEP_QOS)
        self.create_subscription(JointState, JOINT_STATES, self._on_joint_state, STEP_QOS)
        self.create_subscription(WrenchStamped, WRENCH, self._on_wrench, STEP_QOS)
        self.create_subscription(MultiDOFJointTrajectory, DESIRED_TRAJECTORY, self._on_desired,
                                 STEP_QOS)
        self.create_subscription(WrenchStamped, TARGET_WRENCH, self._on_target, STEP_QOS)
        self._inputs = ({}, {}, {}, {})  # joint states, wrenches, desired, targets by step
        self._cache = None

    def _store(self, slot, msg, value=None):
        k = self.steps.index(msg.header.stamp)
        self._inputs[slot][k] = msg if value is None else value
        self._try_step(k)

    def _on_joint_state(self, msg):
        self._store(0, msg)

    def _on_wrench(self, msg):
        self._store(1, msg)

    def _on_desired(self, msg):
        try:
            point = reference_from_msg(msg)
        except (ValueError, IndexError):
            self.count('desired_rejected_malformed')
            return
        self._store(2, msg, point)

    def _on_target(self, msg):
        self._store(3, msg, msg.wrench.force.x)

    def _try_step(self, k):
        stores = self._inputs
        if not self.lockstep:
            # Sensor data of one step, with the latest desired point and target.
            if k <= self.last_step or k not in stores[0] or k not in stores[1]:
                return
            if not (stores[2] and stores[3]):
                return
            js, wr = stores[0][k], stores[1][k]
            raw, f_d = stores[2][max(stores[2])], stores[3][max(stores[3])]
        elif k <= self.last_step:
            if k == self.last_step and self._cache is not None and k in stores[0]:
                self.count('duplicates_answered')
                self._publish(*self._cache)
            return
        else:
            try:
                js, wr, raw, f_d = (s[k] for s in stores)
            except KeyError:
                return
        m = measurement_from_msgs(self.steps.time(k), js, wr)
        reference = self.compensator.step(m, raw, f_d)
        phi_p, phi_f = self.compensator.phi if self.config.mode != 'off' else (0.0, 0.0)
        stamp = self.steps.stamp(k)
        self._cache = (trajectory_msg(stamp, reference), correction_msg(stamp, phi_p, phi_f))
        self.last_step = k
        self.count('references')
        self._publish(*self._cache)
        for store in stores:
            for old in [key for key in store if key < k]:
                del store[old]

    def _publish(self, reference_msg, phi_msg):
        self._phi_pub.publish(phi_msg)
        self._ref_pub.publish(reference_msg)

    def shutdown(self):
        """Save the weights if a save path is configured."""
        if self._save_path:
            self.compensator.save_weights(self._save_path)
            self.get_logger().info(f'weights saved to {self._save_path}')


def main(args=None):
    """Run the compensator node."""
    return run_node(CompensatorNode, args, 'Neural reference compensator (rewrites the '
                    'desired trajectory only).')


if __name__ == '__main__':
    raise SystemExit(main())
