"""Process faults: nodes killed, restarted and signalled as separate `ros2 run` processes."""

import math
import signal
import time

import numpy as np
from outage import (
    check_compensator_outage,
    FORCE_LIMIT,
    restart_unrecorded,
    step_of,
    STEPS,
    TORQUE_LIMIT,
)
from processes import node_args, recorder_args
import pytest

from nnref.analysis.reader import read_bag


@pytest.mark.timeout(90)
def test_sigkill_compensator_then_restart(procs, tmp_path):
    """SIGKILL the compensator mid-run: contact held, no force spike, fault in the bag; restart.

    The controller holds the last valid reference, latches 'reference_lost' N steps after the
    last reference, keeps regulating the force; the recorder keeps recording; a restarted
    compensator resumes compensation and the fault clears.

    A known defect, not fixed: in 3 of 11 runs on 2026-12-22 (default shared-memory transport
    and UDPv4 alike) the recorder never matched the restarted compensator's publishers before
    the run ended (2-4 s), while the controller matched them within 30 ms; each time the killed
    compensator was still in the DDS graph (its lease) when the new one started. The test then
    asserts everything else and reports the run as xfailed, with the reason (README, fault
    table).
    """
    bag_path = tmp_path / 'killed.mcap'
    procs.start('recorder', recorder_args(bag_path))
    procs.start('controller', node_args('controller', 'compensated'))
    procs.start('trajectory', node_args('trajectory', 'compensated'))
    procs.start('compensator', node_args('compensator', 'compensated'))
    time.sleep(1.0)  # let discovery settle before the plant starts stepping
    procs.start('plant', node_args('plant', 'compensated', '-p', 'duration:=5.0',
                                   recorded=True))
    alive = ('controller', 'trajectory', 'recorder')
    procs.wait_for('plant', 'sim time 1.00 s', 60, also_alive=alive + ('compensator',))
    procs.signal('compensator', signal.SIGKILL)
    procs.wait('compensator', 10)
    procs.wait_for('controller', 'reference_lost', 30, also_alive=alive + ('plant',))
    time.sleep(1.0)  # a while without any compensator
    procs.start('compensator2', node_args('compensator', 'compensated'))
    procs.wait_for('controller', 'reference_lost cleared', 40, also_alive=alive + ('plant',))
    assert procs.wait('plant', 60) == 0
    for key in ('controller', 'trajectory', 'compensator2', 'recorder'):
        assert procs.stop(key, signal.SIGINT) == 0, procs.log(key)
        assert 'Traceback' not in procs.log(key)
    bag = read_bag(bag_path)
    if restart_unrecorded(bag):
        print(check_compensator_outage(bag, 1000, max_first_step=0, restart_recorded=False))
        pytest.xfail('known defect: the recorder did not match the restarted compensator '
                     'before the run ended (README, fault table); all else held')
    print(check_compensator_outage(bag, 1000, max_first_step=0))


@pytest.mark.timeout(90)
def test_kill_and_restart_plant_then_controller(procs):
    """Plant SIGKILLed: the controller reports 'sensors_lost'; a new plant run starts over.

    Then the controller is SIGKILLed: the plant reports 'command_timeout' and re-publishes;
    a restarted controller completes the run. Nobody crashes.
    """
    fast = ['-p', 'sensor_timeout:=0.5']
    procs.start('controller', node_args('controller', 'nominal', *fast))
    procs.start('trajectory', node_args('trajectory', 'nominal'))
    procs.start('plant', node_args('plant', 'nominal', '-p', 'duration:=30.0'))
    alive = ('controller', 'trajectory')
    procs.wait_for('plant', 'sim time 1.00 s', 60, also_alive=alive)
    procs.signal('plant', signal.SIGKILL)
    procs.wait('plant', 10)
    procs.wait_for('controller', 'sensors_lost', 10, also_alive=alive)
    procs.start('plant2', node_args('plant', 'nominal', '-p', 'duration:=3.0',
                                    '-p', 'lockstep.resend_timeout:=0.3'))
    procs.wait_for('plant2', 'sim time 1.00 s', 60, also_alive=alive)
    log = procs.log('controller')
    assert 'time_jump' in log and 'sensors_lost cleared' in log
    procs.signal('controller', signal.SIGKILL)
    procs.wait('controller', 10)
    procs.wait_for('plant2', 'command_timeout', 10, also_alive=('trajectory', 'plant2'))
    procs.start('controller2', node_args('controller', 'nominal', *fast))
    assert procs.wait('plant2', 60) == 0
    assert 'finished 600 steps' in procs.log('plant2')
    assert 'command_timeout cleared' in procs.log('plant2')
    for key in ('trajectory', 'controller2'):
        assert procs.stop(key, signal.SIGTERM) == 0, procs.log(key)
    for key in procs.procs:
        assert 'Traceback' not in procs.log(key), procs.log(key)


class _Hostile:
    """Floods /controller/reference_trajectory with 10 bad references per control step."""

    def __init__(self, context):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from nnref.lockstep.topics import (
            JOINT_COMMAND,
            JOINT_STATES,
            REFERENCE_TRAJECTORY,
            WRENCH,
        )
        from nnref.nodes.interface.qos import STEP_QOS

        self.node = Node('hostile', context=context)
        self.pub = self.node.create_publisher(MultiDOFJointTrajectory, REFERENCE_TRAJECTORY,
                                              STEP_QOS)
        self.tau, self.force, self.sent = {}, {}, 0
        # The test's own monitor must not lose anything while it floods: deep queues (its
        # steps too: under load the flood can fall behind a fast lockstep run).
        deep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, JOINT_STATES, self._on_step, deep)
        self.command_sub = self.node.create_subscription(
            JointState, JOINT_COMMAND, lambda m: self.tau.__setitem__(step_of(m), tuple(m.effort)),
            deep)
        self.node.create_subscription(
            WrenchStamped, WRENCH, lambda m: self.force.__setitem__(step_of(m), m.wrench.force.x),
            deep)
        self.done = set()
        self.diagnostics = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == 'controller':
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def rejected(self):
        """Return the controller's reported number of rejected references."""
        return sum(int(value) for key, value in self.diagnostics.items()
                   if key.startswith('references_rejected_'))

    def matched(self):
        """Return True once the controller is matched both ways."""
        return (self.pub.get_subscription_count() >= 1
                and self.command_sub.get_publisher_count() >= 1)

    def _on_step(self, msg):
        from nnref.core.signals import ReferencePoint
        from nnref.nodes.interface.messages import trajectory_msg

        k = step_of(msg)
        if k in self.done or k < 1:
            return  # from step 1 on: the controller has a last valid reference to judge jumps
        self.done.add(k)
        good = ReferencePoint(0.5, 0.0)
        # The jumps are stamped for the next step, which the controller cannot have computed
        # yet: they meet the rate check whatever the timing (stamped k, a late arrival would
        # be rejected as stale or conflict instead).
        bad = [(k, 'base_link', ReferencePoint(math.nan, 0.0)),
               (k, 'base_link', ReferencePoint(0.5, math.inf, vy=math.nan)),
               (k + 1, 'base_link', ReferencePoint(0.5, 0.5)),      # huge jump
               (k + 1, 'base_link', ReferencePoint(0.3, -0.4)),     # jump, far from the tool
               (k, 'base_link', ReferencePoint(3.0, 0.0)),          # outside the workspace
               (k, 'tool0', good),                                  # wrong frame
               (k, '', good),
               (k, 'base_link', ReferencePoint(0.5, 0.0, vy=40.0)),  # too fast
               (k + 1000, 'base_link', good),                       # from the future
               (k - 50, 'base_link', good) if k >= 50 else          # stale
               (k, 'base_link', ReferencePoint(math.nan, math.nan))]
        for step, frame, point in bad:
            out = trajectory_msg(STEPS.stamp(step), point)
            out.header.frame_id = frame
            self.pub.publish(out)
            self.sent += 1


@pytest.mark.timeout(90)
def test_hostile_reference_publisher(procs):
    """NaN, jumps, wrong frames, bad stamps at 10x the rate: all rejected, the run unchanged."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from nnref.core.scenarios import scenario
    from nnref.core.simulation import simulate

    context = Context()
    rclpy.init(context=context, domain_id=procs.domain_id)
    hostile = _Hostile(context)
    executor = EventsExecutor(context=context)
    executor.add_node(hostile.node)
    try:
        procs.start('controller', node_args('controller', 'nominal'))
        procs.start('trajectory', node_args('trajectory', 'nominal'))
        deadline = time.monotonic() + 30.0
        while not hostile.matched():
            assert time.monotonic() < deadline, procs.log('controller')
            executor.spin_once(timeout_sec=0.05)
        procs.start('plant', node_args('plant', 'nominal', '-p', 'duration:=2.0',
                                       subscribers=('hostile',)))
        while procs.procs['plant'].poll() is None:
            executor.spin_once(timeout_sec=0.01)
            for key in ('controller', 'trajectory'):
                assert procs.procs[key].poll() is None, procs.log(key)
        deadline = time.monotonic() + 5.0  # periodic /diagnostics (1 s) after the last one
        while time.monotonic() < deadline and hostile.rejected() < hostile.sent:
            executor.spin_once(timeout_sec=0.01)
        assert procs.procs['plant'].returncode == 0, procs.log('plant')
        procs.stop('controller', signal.SIGINT)
    finally:
        executor.shutdown()
        hostile.node.destroy_node()
        rclpy.try_shutdown(context=context)
    n = 400
    assert sorted(hostile.tau) == list(range(n))
    tau = np.array([hostile.tau[k] for k in range(n)])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TORQUE_LIMIT)
    assert max(hostile.force.values()) < FORCE_LIMIT
    core = simulate(scenario('nominal'), 2.0)
    difference = float(np.max(np.abs(tau - core.tau)))
    log = procs.log('controller')
    for reason in ('non_finite', 'rate', 'workspace', 'frame', 'limits', 'future', 'stale'):
        assert f'({reason})' in log, reason
    rejected = {key[len('references_rejected_'):]: int(value)
                for key, value in hostile.diagnostics.items()
                if key.startswith('references_rejected_')}
    # Every bad reference that reached the controller was rejected; a flood can overflow the
    # reliable keep_last(100) queue under load, so DDS may drop a few before delivery. None
    # was used: the torques equal the clean core run (below). A valid reference displaced past
    # its timeout (a held step, counted) is rejected too when it arrives late.
    held = int(hostile.diagnostics['references_held'])
    assert 0.9 * hostile.sent <= sum(rejected.values()) <= hostile.sent + held, (rejected, held)
    print(f'hostile: {hostile.sent} bad references for {n} steps, rejected {rejected}; '
          f'held {held}; max |tau - core| {difference:.2e} N m; max force '
          f'{max(hostile.force.values()):.1f} N')
    if held == 0:
        # No valid reference was displaced by the flood: the run is the clean core run.
        assert difference < 1e-9
    else:
        # Under CPU load the flood can delay or displace a valid reference past its timeout:
        # the controller then holds the last valid one (counted), never a bad one. Torque and
        # force limits were asserted above.
        assert held <= 10, held


@pytest.mark.timeout(90)
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_every_node_cleanly(procs, tmp_path, signum):
    """SIGINT / SIGTERM to each node of a running graph: exit 0, no traceback, bag complete."""
    bag_path = tmp_path / 'signal.mcap'
    procs.start('recorder', recorder_args(bag_path))
    for name in ('controller', 'trajectory', 'compensator'):
        procs.start(name, node_args(name, 'compensated'))
    procs.start('plant', node_args('plant', 'compensated', '-p', 'duration:=0.0',
                                   recorded=True))
    procs.wait_for('plant', 'sim time 1.00 s', 60,
                   also_alive=('controller', 'trajectory', 'compensator', 'recorder'))
    for key in ('compensator', 'controller', 'plant', 'trajectory', 'recorder'):
        assert procs.stop(key, signum, timeout=15.0) == 0, procs.log(key)
        assert 'Traceback' not in procs.log(key), procs.log(key)
    bag = read_bag(bag_path)
    assert not bag.truncated and len(bag.messages['/joint_states']) >= 200


@pytest.mark.timeout(60)
def test_user_input_errors_are_one_line(tmp_path):
    """Bad flags, a missing or broken parameter file, a wrong type: one line, exit != 0."""
    import subprocess

    wrong_type = tmp_path / 'wrong_type.yaml'
    wrong_type.write_text('controller:\n  ros__parameters:\n    gains:\n      force_mass: 1\n')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('controller:\n  ros__parameters:\n    gains: [unclosed\n')
    cases = [
        (['--bogus'], 'unrecognized arguments: --bogus'),
        (['--ros-args', '--params-file', '/nonexistent.yaml'], 'cannot read parameter file'),
        (['--ros-args', '--params-file', str(broken)], "Couldn't parse params file"),
        (['--ros-args', '--params-file', str(wrong_type)], "'gains.force_mass' has the wrong"),
        (['--ros-args', '-p', 'safety.stop.force_limit:=-1.0'],
         "'safety.stop.force_limit' = -1.0 is out of range"),
    ]
    for args, expected in cases:
        done = subprocess.run(['ros2', 'run', 'nnref', 'controller', *args], timeout=30,
                              stdin=subprocess.DEVNULL, capture_output=True, text=True)
        lines = (done.stdout + done.stderr).strip().splitlines()
        assert done.returncode != 0, args
        assert len(lines) == 1 and expected in lines[0], (args, lines)
