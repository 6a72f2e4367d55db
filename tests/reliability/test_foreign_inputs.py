"""Faults from outside the graph (issue 16, items 1-8): a foreign participant on the domain.

The cell runs as separate `ros2 run` processes (plant, controller, task, compensator); a
foreign rclpy node in the test process, on the cell's domain, publishes what an outside tester
would: joint states with swapped or unknown names, NaN, 1e30 rad, stamped 30 steps back or far
ahead; wrenches in the tool frame, NaN or 1e30 N; a reference stamped 15 steps ahead beside the
task (the rate-limit bypass); /clock at -100 s and 10^6 s. Each is rejected before it can
replace the plant's sample (or the compensator's reference) of its step, counted by reason in
/diagnostics, the second publishers are reported, and the torques are the clean core run's.

Each verdict depends on where a node's sequence of steps is when the foreign message arrives
(a sample stamped k + 1 continues a sequence at k and is 'future' to one still at k - 1), so
the foreign node fixes that place: it injects the faults of step k once the command of step k
came (every cell node accepted step k: the command needs the reference, the reference the
task's answer), and the plant runs at most one step ahead of the foreign node's
/recorder/progress (``lockstep.recorder_lead`` 1), which it publishes after its faults: no
node has step k + 1 before the faults of step k were sent. (A fresh clone's CI run triggered
them on /joint_states k: the task had not taken step k yet and counted the swapped-name sample
of step k + 1 'future'.)
"""

import math
import signal
import time

import numpy as np
from outage import step_of, STEPS
from processes import node_args
import pytest

FOREIGN_DELAY = 5.0
"""s the plant waits once its subscribers are there: DDS discovery of the foreign node by
every cell node (measured up to 2 s behind the others on the loaded machine)."""

DURATION = 2.0
N = 400
CLOCKS = 5


class _Foreign:
    """A foreign node: injects one fault at chosen plant steps, records what the cell does."""

    def __init__(self, context, core):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from nnref.lockstep.topics import (
            CLOCK,
            JOINT_COMMAND,
            JOINT_STATES,
            RECORDER_PROGRESS,
            REFERENCE_TRAJECTORY,
            WRENCH,
        )
        from nnref.nodes.interface.qos import reliable, STEP_QOS

        self.core = core
        self.node = Node('foreign', context=context)
        self.js_pub = self.node.create_publisher(JointState, JOINT_STATES, STEP_QOS)
        self.wrench_pub = self.node.create_publisher(WrenchStamped, WRENCH, STEP_QOS)
        self.ref_pub = self.node.create_publisher(MultiDOFJointTrajectory, REFERENCE_TRAJECTORY,
                                                  STEP_QOS)
        self.clock_pub = self.node.create_publisher(Clock, CLOCK, 10)
        self.progress_pub = self.node.create_publisher(Clock, RECORDER_PROGRESS, reliable(1))
        self.progress = Clock()  # the step whose faults went out, published after them
        self.paced = []  # per command: did the plant subscribe to the progress (pace the run)
        deep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.tau = {}
        self.command_sub = self.node.create_subscription(JointState, JOINT_COMMAND,
                                                         self._on_command, deep)
        # Read by no one: the plant's start condition names this node's /joint_states reader.
        self.node.create_subscription(JointState, JOINT_STATES, lambda msg: None, deep)
        self.status = {}
        self.seen_levels = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)
        self.done = set()
        self.injected = []
        self.faults = {
            60: self._swapped_names, 70: self._unknown_names, 80: self._three_joints,
            90: self._nan_state, 100: self._huge_state, 110: self._old_state,
            120: self._far_state, 130: self._ahead_state, 140: self._tool_frame_wrench,
            150: self._nan_wrench, 160: self._huge_wrench, 170: self._rate_bypass}
        # /clock is best effort, depth 1 at the compensator: the plant's next clock can
        # overwrite a foreign one before it is taken; each is sent CLOCKS times.
        self.faults.update({180 + 2 * i: self._negative_clock for i in range(CLOCKS)})
        self.faults.update({200 + 2 * i: self._far_clock for i in range(CLOCKS)})

    def _on_diagnostics(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.status[status.name] = (status.level, status.message, values)
            if 'second_publisher' in status.message:
                self.seen_levels[status.name] = status.level

    def counters(self, name):
        return self.status.get(name, (None, '', {}))[2]

    def matched(self):
        return (self.ref_pub.get_subscription_count() >= 1
                and self.js_pub.get_subscription_count() >= 3
                and self.command_sub.get_publisher_count() >= 1)

    def _on_command(self, msg):
        """Step k's command: inject the faults of step k, then let the plant take k + 1."""
        k = step_of(msg)
        self.tau.setdefault(k, tuple(msg.effort))
        if k not in self.done and k in self.faults:
            self.faults[k](k)
            self.injected.append(k)
        self.done.add(k)
        self.paced.append(self.progress_pub.get_subscription_count() >= 1)
        self.progress.clock = STEPS.stamp(k)
        self.progress_pub.publish(self.progress)

    # --- joint states (items 1, 3, 4) -----------------------------------------------------

    def _state(self, k, q, qd, names=('joint1', 'joint2'), effort=None):
        from sensor_msgs.msg import JointState

        msg = JointState(name=list(names), position=[float(v) for v in q],
                         velocity=[float(v) for v in qd],
                         effort=[float(v) for v in (effort if effort is not None else ())])
        msg.header.stamp = STEPS.stamp(k)
        self.js_pub.publish(msg)

    def _core_state(self, k):
        return self.core.q[k], self.core.qd[k]

    def _swapped_names(self, k):
        # The plant's next sample, joints named in reverse order: read by name it is the
        # plant's own (read by position a 200 N·m command).
        q, qd = self._core_state(k + 1)
        self._state(k + 1, q[::-1], qd[::-1], names=('joint2', 'joint1'))

    def _unknown_names(self, k):
        self._state(k + 1, (0.0, 0.5), (0.0, 0.0), names=('shoulder', 'elbow'))

    def _three_joints(self, k):
        self._state(k + 1, (0.0, 0.5, 0.1), (0.0, 0.0, 0.0),
                    names=('joint1', 'joint2', 'joint3'))

    def _nan_state(self, k):
        self._state(k + 1, (math.nan, 0.5), (0.0, 0.0))

    def _huge_state(self, k):
        self._state(k + 1, (1e30, 0.5), (0.0, 0.0))

    def _old_state(self, k):
        self._state(k - 30, *self._core_state(k - 30))

    def _far_state(self, k):
        self._state(k + 100000, *self._core_state(k))

    def _ahead_state(self, k):
        self._state(k + 15, *self._core_state(k + 15))

    # --- wrench (item 2) ------------------------------------------------------------------

    def _wrench(self, k, fx, frame='base_link'):
        from nnref.nodes.interface.messages import wrench_msg

        msg = wrench_msg(STEPS.stamp(k), (fx, 0.0))
        msg.header.frame_id = frame
        self.wrench_pub.publish(msg)

    def _tool_frame_wrench(self, k):
        self._wrench(k + 1, 68.0, frame='tool0')

    def _nan_wrench(self, k):
        self._wrench(k + 1, math.nan)

    def _huge_wrench(self, k):
        self._wrench(k + 1, 1e30)

    # --- reference (item 5) and clock (item 7) ---------------------------------------------

    def _rate_bypass(self, k):
        from nnref.core.signals import ReferencePoint
        from nnref.nodes.interface.messages import trajectory_msg

        x, y = self.core.reference[k + 15][:2]
        self.ref_pub.publish(trajectory_msg(STEPS.stamp(k + 15),
                                            ReferencePoint(float(x), float(y) + 0.14)))

    def _clock(self, sec):
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec = sec
        self.clock_pub.publish(msg)

    def _negative_clock(self, k):
        self._clock(-100)

    def _far_clock(self, k):
        self._clock(1_000_000)


@pytest.mark.timeout(120)
def test_foreign_sensor_reference_and_clock_messages_are_rejected(procs):
    """Items 1-8: every foreign message rejected and counted; the torques are the core's."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from nnref.core.scenarios import scenario
    from nnref.core.simulation import simulate

    core = simulate(scenario('compensated'), DURATION)
    context = Context()
    rclpy.init(context=context, domain_id=procs.domain_id)
    foreign = _Foreign(context, core)
    executor = EventsExecutor(context=context)
    executor.add_node(foreign.node)
    cell = ('controller', 'trajectory', 'compensator')
    try:
        for key in cell:
            procs.start(key, node_args(key, 'compensated'))
        deadline = time.monotonic() + 40.0
        while not foreign.matched():
            assert time.monotonic() < deadline, procs.log('controller')
            executor.spin_once(timeout_sec=0.05)
        # Matching is one-sided: this node's publishers matched every node's reader, but a
        # reader that did not know them yet ignored what they sent (a fresh clone's run: the
        # compensator learned of them 1.5 s after the plant started and rejected none of the
        # foreign messages). No node's view of them can be watched before the plant
        # publishes, so the plant waits FOREIGN_DELAY more after its start condition.
        procs.start('plant', node_args('plant', 'compensated', '-p', f'duration:={DURATION}',
                                       '-p', f'start_delay:={FOREIGN_DELAY}',
                                       '-p', 'lockstep.recorder_lead:=1',
                                       subscribers=('foreign',)))
        while procs.procs['plant'].poll() is None:
            executor.spin_once(timeout_sec=0.01)
            for key in cell:
                assert procs.procs[key].poll() is None, procs.log(key)
        deadline = time.monotonic() + 4.0  # the periodic /diagnostics (1 s) after the end
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        assert procs.procs['plant'].returncode == 0, procs.log('plant')
        for key in cell:
            assert procs.stop(key, signal.SIGINT) == 0, procs.log(key)
    finally:
        executor.shutdown()
        foreign.node.destroy_node()
        rclpy.try_shutdown(context=context)
    for key in procs.procs:
        assert 'Traceback' not in procs.log(key), procs.log(key)
    assert sorted(foreign.injected) == sorted(foreign.faults)
    assert all(foreign.paced), 'the plant did not read the foreign /recorder/progress'
    assert 'finished 400 steps' in procs.log('plant')
    # Nothing lost, no stall (no step re-published), the clean core run's torques.
    assert sorted(foreign.tau) == list(range(N))
    tau = np.array([foreign.tau[k] for k in range(N)])
    difference = float(np.max(np.abs(tau - core.tau[:N])))
    plant = foreign.counters('plant')
    assert int(plant['steps_resent']) == 0, plant  # every counter is published from 0
    controller = foreign.counters('controller')
    compensator = foreign.counters('compensator')
    trajectory = foreign.counters('trajectory')
    print(f'max |tau - core| {difference:.2e} N m; controller {controller}; '
          f'compensator {compensator}')
    assert difference <= 1e-9
    expected_js = {'names': 2, 'non_finite': 1, 'bounds': 1, 'backward': 1, 'future': 2}
    for name, counters in (('controller', controller), ('compensator', compensator),
                           ('trajectory', trajectory)):
        for reason, n in expected_js.items():
            assert int(counters.get(f'joint_states_rejected_{reason}', 0)) == n, (name, reason)
        assert int(counters['time_jumps']) == 0, name
    for counters in (controller, compensator):
        for reason in ('frame', 'non_finite', 'bounds'):
            assert int(counters.get(f'wrench_rejected_{reason}', 0)) == 1, reason
    assert int(controller.get('references_rejected_rate', 0)) == 1
    assert int(controller.get('references_held', 0)) == 0
    for reason in ('invalid', 'future'):
        assert 1 <= int(compensator.get(f'clock_rejected_{reason}', 0)) <= CLOCKS, reason
    assert 'diverged' not in foreign.status['compensator'][1]
    # The foreign publishers were reported (items 6, 8): ERROR for the plant's topics.
    from diagnostic_msgs.msg import DiagnosticStatus
    for name in ('controller', 'compensator', 'trajectory'):
        assert foreign.seen_levels.get(name) == DiagnosticStatus.ERROR, name
