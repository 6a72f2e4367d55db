"""Faults from outside the graph through stamps, disks and files (issue 16, items 10-14).

Each fault is injected from a separate process or file: a foreign rclpy participant in this
test process publishing pre-1970 stamps and messages the graph rejects, a tmpfs that is full,
weight files that are no weight files. The nodes run as separate `ros2 run` processes, the
scripts as the user starts them.
"""

import dataclasses
import json
import os
import pathlib
import signal
import subprocess
import time

import numpy as np
from processes import Processes, recorder_args
import pytest

from nnref.analysis.metrics import compute_metrics
from nnref.analysis.reader import read_bag
from nnref.analysis.report import analyze_bag
from nnref.analysis.signals import signals_from_simulation
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate
from nnref.nodes.interface.messages import StepClock

ROOT = pathlib.Path(__file__).resolve().parents[2]
CELL_LOGS = ROOT / 'bags' / 'logs' / 'cell'
STEPS = StepClock(0.005)


class Foreign:
    """A foreign participant: an rclpy node in this process, on a given ROS domain."""

    def __init__(self, domain_id):
        """Create the node in a context of its own."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('foreign', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.publishers = {}

    def publisher(self, msg_type, topic):
        """Return a reliable publisher of ``topic`` (created once)."""
        from nnref.nodes.interface.qos import STEP_QOS

        if topic not in self.publishers:
            self.publishers[topic] = self.node.create_publisher(msg_type, topic, STEP_QOS)
        return self.publishers[topic]

    def wait_matched(self, topic, count=1, timeout=30.0):
        """Wait until ``count`` subscriptions match the publisher of ``topic``."""
        deadline = time.monotonic() + timeout
        while self.publishers[topic].get_subscription_count() < count:
            assert time.monotonic() < deadline, f'nobody subscribed to {topic}'
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        """Destroy the node and shut its context down."""
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _stamp(sec, nanosec=0):
    from builtin_interfaces.msg import Time

    return Time(sec=sec, nanosec=nanosec)


def _wrench(stamp, fx=0.0):
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = 'base_link'
    msg.wrench.force.x = fx
    return msg


def _diagnostics(stamp):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    msg = DiagnosticArray(status=[DiagnosticStatus(name='foreign', message='hello')])
    msg.header.stamp = stamp
    return msg


def _one_error_line(log):
    lines = [line for line in log.splitlines() if '[ERROR]' in line]
    assert len(lines) == 1, log
    return lines[0]


def _nnref_processes():
    out = subprocess.run(['ps', '-eo', 'pid=,args='], capture_output=True, text=True,
                         check=True).stdout
    mine = f'{ROOT}/ros2_ws/install/nnref/lib/nnref/'
    return {line.split(None, 1)[0] for line in out.splitlines() if mine in line}


def _script(args, **kwargs):
    return subprocess.Popen(['bash', *map(str, args)], cwd=ROOT, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=dict(os.environ), **kwargs)


def _finish(proc, timeout):
    try:
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def _no_traceback_in_cell_logs():
    for log in CELL_LOGS.glob('*.log'):
        assert 'Traceback' not in log.read_text(), log


# --- item 10: stamps before 1970 ---------------------------------------------------------


def _handshake(procs, publisher, msg, topic, timeout=30.0):
    """Publish ``msg`` (stamped before 1970) every 0.1 s until the recorder warns about it.

    The warning proves that the recorder's side of the match is up (a publisher's
    subscription count can be ahead of it). Returns how many were sent.
    """
    deadline = time.monotonic() + timeout
    sent = 0
    while f'{topic}: stamp' not in procs.log('recorder'):
        assert time.monotonic() < deadline and procs.procs['recorder'].poll() is None, \
            procs.log('recorder')
        publisher.publish(msg)
        sent += 1
        time.sleep(0.1)
    return sent


@pytest.mark.timeout(90)
def test_recorder_keeps_messages_stamped_before_1970_and_finalizes_the_bag(tmp_path):
    """Pre-1970 stamps: the recorder keeps every message and finalizes the bag.

    They are logged with the reception time (bytes unchanged), one warning per topic; SIGINT
    then finishes the bag (exit 0).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped

    with Processes(str(tmp_path)) as procs:
        bag_path = tmp_path / 'stamps.mcap'
        procs.start('recorder', recorder_args(bag_path))
        foreign = Foreign(procs.domain_id)
        try:
            wrench = foreign.publisher(WrenchStamped, '/ft_sensor/wrench')
            diagnostics = foreign.publisher(DiagnosticArray, '/diagnostics')
            foreign.wait_matched('/ft_sensor/wrench')
            foreign.wait_matched('/diagnostics')
            _handshake(procs, wrench, _wrench(_stamp(-5), fx=-5.0), '/ft_sensor/wrench')
            _handshake(procs, diagnostics, _diagnostics(_stamp(-100)), '/diagnostics')
            sent = [(1, 0), (2, 0), (-2**31, 999_999_999), (3, 0)]
            for sec, nanosec in sent:
                wrench.publish(_wrench(_stamp(sec, nanosec), fx=float(sec)))
            diagnostics.publish(_diagnostics(_stamp(-1)))
            time.sleep(1.0)  # let them arrive (reliable, matched both ways)
            assert procs.stop('recorder', signal.SIGINT) == 0, procs.log('recorder')
        finally:
            foreign.close()
        log = procs.log('recorder')
        assert 'Traceback' not in log and '[ERROR]' not in log, log
        warnings = [line for line in log.splitlines() if 'before 1970' in line and 'WARN' in line]
        assert len(warnings) == 2, log  # one per topic, not one per message
        bag = read_bag(bag_path)
        assert not bag.truncated  # summary written: finalized
        got = [(m.header.stamp.sec, m.header.stamp.nanosec)
               for _, m in bag.messages['/ft_sensor/wrench']]
        handshakes = got.count((-5, 0))
        assert handshakes >= 1
        assert sorted(stamp for stamp in got if stamp != (-5, 0)) == sorted(sent)  # all there
        diagnostics_got = [m.header.stamp.sec for _, m in bag.messages['/diagnostics']]
        assert diagnostics_got.count(-1) == 1 and set(diagnostics_got) == {-100, -1}
        assert ('logged with the reception time (stamp before 1970): /diagnostics '
                f'{len(diagnostics_got)}, /ft_sensor/wrench {handshakes + 1}') in log


# --- item 11: a full disk ----------------------------------------------------------------


@pytest.mark.timeout(90)
def test_recorder_on_a_full_disk_stops_with_one_line(small_disk, tmp_path):
    """ENOSPC: one error line, exit 1, no traceback; the bag is a readable prefix."""
    from geometry_msgs.msg import WrenchStamped

    with Processes(str(tmp_path)) as procs:
        disk = small_disk(32)
        bag_path = disk / 'full.mcap'
        procs.start('recorder', recorder_args(bag_path, '-p', 'chunk_size:=4096',
                                              '-p', 'flush_period:=0.05'))
        foreign = Foreign(procs.domain_id)
        try:
            wrench = foreign.publisher(WrenchStamped, '/ft_sensor/wrench')
            foreign.wait_matched('/ft_sensor/wrench')
            _handshake(procs, wrench, _wrench(_stamp(-1)), '/ft_sensor/wrench')
            deadline = time.monotonic() + 60
            k = 0
            while procs.procs['recorder'].poll() is None:
                assert time.monotonic() < deadline, procs.log('recorder')
                for _ in range(20):
                    wrench.publish(_wrench(STEPS.stamp(k), fx=k * 1.2345678))
                    k += 1
                time.sleep(0.01)
            assert procs.wait('recorder', 10) == 1
        finally:
            foreign.close()
        log = procs.log('recorder')
        assert 'Traceback' not in log, log
        line = _one_error_line(log)
        assert f'cannot write {bag_path}: No space left on device; recording stopped' in line
        bag = read_bag(bag_path)
        assert bag.truncated and bag.recovered >= 100
        steps = [STEPS.index(m.header.stamp) for _, m in bag.messages['/ft_sensor/wrench']
                 if m.header.stamp.sec >= 0]  # without the handshake's
        assert steps == list(range(len(steps)))  # everything up to the failure is there
        print(f'full disk: sent {k}, recovered {len(steps)}; {line}')


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_cell_runs_to_its_end_when_the_recorder_dies_on_a_full_disk(small_disk):
    """cell.sh --record onto a full disk: the run completes, the recording failure is reported.

    The torques are the clean run's, the other nodes stop cleanly, the script exits 1.
    """
    # 48 KiB: the first chunks fit (the recorder writes one per wall second), the 4 s run's
    # ~190 KB do not.
    disk = small_disk(48)
    bag_path = disk / 'cell.mcap'
    before = _nnref_processes()
    cell = _script([ROOT / 'scripts' / 'cell.sh', '--direct', '--scenario', 'nominal',
                    '--duration', '4', '--record', bag_path])
    out, err = _finish(cell, 200)
    assert cell.returncode == 1, out + err
    assert 'finished 800 steps' in out, out + err
    assert 'unclean' not in err and 'Traceback' not in out + err, err
    assert 'warning: recorder exited (status 1) during the run: cannot write' in err, err
    assert f'[cell] error: the recording failed (recorder exit 1: cannot write {bag_path}' \
           in err, err
    assert _nnref_processes() <= before, 'the cell left node processes behind'
    _no_traceback_in_cell_logs()
    bag = read_bag(bag_path)
    assert bag.truncated
    commands = bag.messages['/controller/joint_command']
    steps = [STEPS.index(m.header.stamp) for _, m in commands]
    assert steps == list(range(len(steps))) and 50 <= len(steps) < 800
    tau = np.array([list(m.effort) for _, m in commands])
    core = simulate(scenario('nominal'), 4.0)
    assert np.max(np.abs(tau - core.tau[:len(steps)])) <= 1e-9
    print(f'cell on a full disk: {len(steps)} of 800 steps in the bag, {bag.recovered} '
          'messages recovered; the run finished all 800 steps')


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_demo_completes_the_run_when_its_recording_fails(small_disk, tmp_path):
    """demo.sh whose bag lies on a full disk: the scenario runs to its end, then exit 1.

    One error line per failed recording, no analysis.
    """
    disk = small_disk(16)
    output = tmp_path / 'out'
    output.mkdir()
    (disk / 'nominal.mcap').touch()
    small_disk.bind(disk / 'nominal.mcap', output / 'nominal.mcap')  # only the bag is full
    before = _nnref_processes()
    demo = _script([ROOT / 'scripts' / 'demo.sh', '--scenario', 'nominal', '--duration', '2',
                    '--output', output, '--overwrite'])  # the bag's file is there
    out, err = _finish(demo, 200)
    assert demo.returncode == 1, out + err
    assert 'nominal     finished 2.0 s of sim time' in out, out + err
    assert "[demo] error: the recording of 'nominal': recorder exit 1: cannot write" in err, err
    assert 'no analysis' in err and 'Traceback' not in out + err, err
    assert not (output / 'metrics.json').exists()
    assert _nnref_processes() <= before, 'the demo left node processes behind'
    for log in (output / 'logs' / 'nominal').glob('*.log'):
        assert 'Traceback' not in log.read_text(), log
    assert read_bag(output / 'nominal.mcap').truncated


# --- item 12: weight files -----------------------------------------------------------------


@pytest.mark.timeout(90)
def test_weights_load_path_refuses_what_is_no_weight_file(tmp_path):
    """weights.load_path:=/dev/zero, a FIFO, booleans: one line, exit 2, nothing blocks."""
    fifo = tmp_path / 'weights.fifo'
    os.mkfifo(fifo)
    from nnref.core.compensator import CompensatorConfig, ReferenceCompensator

    net = ReferenceCompensator(CompensatorConfig(method='network')).network.config
    booleans = tmp_path / 'booleans.json'
    booleans.write_text(json.dumps({
        'format': 'nnref-weights-1', 'inputs': net.inputs, 'hidden': net.hidden,
        'outputs': net.outputs, 'w1': [[True] * (net.inputs + 1)] * net.hidden,
        'w2': [[0.0] * (net.hidden + 1)] * net.outputs}))
    for path, expected in (('/dev/zero', 'not a regular file'),
                           (fifo, 'not a regular file'),
                           (booleans, 'w1[0][0] = True is not a number')):
        done = subprocess.run(['ros2', 'run', 'nnref', 'compensator', '--ros-args', '-p',
                               'method:=network', '-p', f'weights.load_path:={path}'],
                              stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=30)
        # The node's start-up INFO line ('lockstep timing ...') comes before the load.
        lines = [line for line in (done.stdout + done.stderr).strip().splitlines()
                 if not line.startswith('[INFO]')]
        assert done.returncode == 2, (path, lines)
        assert len(lines) == 1 and expected in lines[0], (path, lines)


@pytest.mark.timeout(90)
def test_compensator_save_onto_a_full_disk_exits_1_and_keeps_the_old_file(small_disk):
    """compensator.sh --save onto a full disk: one error line, exit 1, the old file kept.

    The save is atomic: the previous weights file is unchanged, no temporary file is left.
    """
    from nnref.core.compensator import ReferenceCompensator

    disk = small_disk(64)
    target = disk / 'w.json'
    ReferenceCompensator().save_state(target)
    previous = target.read_bytes()
    small_disk.fill(disk)
    comp = _script([ROOT / 'scripts' / 'compensator.sh', '--save', target])
    try:
        deadline = time.monotonic() + 60
        log = b''
        while b'lockstep timing' not in log:  # the node is up (its first log line)
            assert comp.poll() is None and time.monotonic() < deadline, comp.communicate()
            log += os.read(comp.stderr.fileno(), 4096)
        comp.send_signal(signal.SIGINT)
        out, err = _finish(comp, 30)
    finally:
        if comp.poll() is None:
            os.killpg(comp.pid, signal.SIGKILL)
    err = log.decode() + err
    assert comp.returncode == 1, out + err
    assert 'Traceback' not in out + err
    line = _one_error_line(out + err)
    assert f'cannot save the law state to {target}: No space left on device' in line
    assert target.read_bytes() == previous
    assert sorted(p.name for p in disk.iterdir()) == ['filler', 'w.json']


# --- item 13: the scripts' --duration and node errors --------------------------------------


def test_scripts_check_duration_before_starting_anything():
    """--duration below one step or above the plant's range: one line, exit 2, nothing run."""
    from dataclasses import fields

    from nnref.core.schema import spec_of
    from nnref.nodes.plant_node import PlantOptions

    (duration,) = [spec_of(f) for f in fields(PlantOptions) if f.name == 'duration']
    above = f'{duration.high * 2:.0f}'
    before = _nnref_processes()
    for script in ('cell.sh', 'demo.sh'):
        for value in ('0.001', '2000000', above, '-1', 'abc'):
            start = time.monotonic()
            done = subprocess.run(['bash', str(ROOT / 'scripts' / script), '--duration', value],
                                  stdin=subprocess.DEVNULL, capture_output=True, text=True,
                                  timeout=60)
            lines = done.stderr.strip().splitlines()
            assert done.returncode == 2, (script, value, done.stderr)
            assert len(lines) == 1 and f"got '{value}'" in lines[0], (script, value, lines)
            assert f'to {duration.high:.0f}' in lines[0]  # the plant's own upper bound
            assert time.monotonic() - start < 10  # refused before setup and start-up
    assert _nnref_processes() <= before


@pytest.mark.timeout(120)
def test_cell_reports_the_node_error_line(tmp_path):
    """A node that fails at start-up: the cell prints that node's own line, exit 1."""
    existing = tmp_path / 'exists.mcap'
    existing.write_bytes(b'keep me')
    cell = _script([ROOT / 'scripts' / 'cell.sh', '--direct', '--duration', '1', '--record',
                    existing])
    out, err = _finish(cell, 100)
    assert cell.returncode == 1, out + err
    lines = [line for line in err.splitlines() if line.startswith('[cell] error:')]
    assert len(lines) == 1, err
    assert f'recorder died: recorder: error: output {existing} exists' in lines[0]
    assert existing.read_bytes() == b'keep me'


# --- items 10 and 14: foreign messages in a recorded cell --------------------------------


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_foreign_messages_in_a_recorded_cell(tmp_path):
    """Foreign messages in a recorded cell change neither the run nor its metrics.

    A foreign participant publishes a 3-joint state, a jumping reference and pre-1970 stamps:
    the cell runs on, the bag is final, its torques are those of the clean core run, and the
    analysis gives the clean run's metrics. A second publisher on /joint_states makes the run
    void all the same (issue 19: it cannot be told apart from another graph's): the cell
    exits 1 with one line saying so, the report is marked void.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from nnref.core.signals import ReferencePoint
    from nnref.nodes.interface.messages import trajectory_msg

    bag_path = tmp_path / 'cell.mcap'
    foreign = Foreign(int(os.environ['ROS_DOMAIN_ID']))
    cell = _script([ROOT / 'scripts' / 'cell.sh', '--direct', '--scenario', 'nominal',
                    '--duration', '2', '--record', bag_path])
    try:
        topics = {'/joint_states': JointState, '/controller/reference_trajectory':
                  MultiDOFJointTrajectory, '/diagnostics': DiagnosticArray,
                  '/compensator/correction': Vector3Stamped}
        for topic, msg_type in topics.items():
            foreign.publisher(msg_type, topic)
        for topic in topics:
            foreign.wait_matched(topic, timeout=120)  # the recorder subscribes to each
        plant_log = CELL_LOGS / 'plant.log'
        deadline = time.monotonic() + 150
        while not (plant_log.exists() and 'sim time 1.00 s' in plant_log.read_text()):
            assert cell.poll() is None and time.monotonic() < deadline, cell.communicate()
            foreign.executor.spin_once(timeout_sec=0.05)
        k = 100  # a step the graph has computed already
        three = JointState(name=['joint1', 'joint2', 'joint3'], position=[0.3, 1.2, 0.5],
                           velocity=[0.0, 0.0, 0.0], effort=[0.0, 0.0, 0.0])
        three.header.stamp = STEPS.stamp(k)
        foreign.publishers['/joint_states'].publish(three)
        jump = trajectory_msg(STEPS.stamp(k), ReferencePoint(0.55, 0.3))
        foreign.publishers['/controller/reference_trajectory'].publish(jump)
        foreign.publishers['/diagnostics'].publish(_diagnostics(_stamp(-100)))
        correction = Vector3Stamped()
        correction.header.stamp = _stamp(-1)
        foreign.publishers['/compensator/correction'].publish(correction)
        out, err = _finish(cell, 150)
    finally:
        foreign.close()
    assert cell.returncode == 1, out + err
    assert 'finished 400 steps' in out
    errors = [line for line in err.splitlines() if line.startswith('[cell] error:')]
    assert len(errors) == 1 and errors[0].startswith(
        f'[cell] error: {bag_path}: void: a second publisher on /joint_states'), err
    _no_traceback_in_cell_logs()
    recorder_log = (CELL_LOGS / 'recorder.log').read_text()
    assert recorder_log.count('before 1970') == 3, recorder_log  # 2 warnings + the summary
    bag = read_bag(bag_path)
    assert not bag.truncated
    assert [m.header.stamp.sec for _, m in bag.messages['/diagnostics']
            if m.status and m.status[0].name == 'foreign'] == [-100]
    assert any(len(m.name) == 3 for _, m in bag.messages['/joint_states'])
    core = simulate(scenario('nominal'), 2.0)
    tau = np.array([list(m.effort) for _, m in bag.messages['/controller/joint_command']])
    assert tau.shape == core.tau.shape and np.max(np.abs(tau - core.tau)) <= 1e-9
    report = analyze_bag(bag_path)
    # The clean run's metrics, on the bag's time axis (stamps sec + nanosec * 1e-9 differ from
    # k * period in the last bit, which moves a window boundary by one sample).
    stamps = [STEPS.stamp(k) for k in range(len(core.t))]
    on_stamps = dataclasses.replace(core, t=np.array([s.sec + s.nanosec * 1e-9 for s in stamps]))
    clean = compute_metrics(signals_from_simulation(on_stamps, with_correction=False))
    for name, value in clean.to_dict().items():
        got = report.metrics.to_dict()[name]
        assert got == pytest.approx(value, abs=1e-9), (name, got, value)
    assert report.ignored['/joint_states'] == {'not_plant_joints': 1}
    # Recorded after the step's own reference: a second, different one for the step.
    assert report.ignored['/controller/reference_trajectory'] == {'conflict': 1}
    assert report.ignored['/compensator/correction'] == {'not_a_plant_step': 1}
    assert 'the controller reported' in report.note
    assert report.void.startswith('a second publisher on /joint_states during the run')
    print(f'foreign messages in a recorded cell: y max error {report.metrics.y_max_error:.6f} m '
          f'(clean {clean.y_max_error:.6f} m); {report.note}')
