"""Foreign messages in a bag do not change the metrics: only what the graph used counts."""

import math

from conftest import _header, _trajectory, _vector, DT, step_response, write_run
import numpy as np

from nnref.analysis.kinematics import tool_position
from nnref.analysis.reader import read_bag
from nnref.analysis.report import analyze_bag

JOINT_STATE = 'sensor_msgs/msg/JointState'
TRAJECTORY = 'trajectory_msgs/msg/MultiDOFJointTrajectory'
WRENCH = 'geometry_msgs/msg/WrenchStamped'


def _joint_state(writer, tk, names, position):
    writer.write_object('/joint_states', JOINT_STATE, {
        'header': _header(tk), 'name': names, 'position': position,
        'velocity': [0.0] * len(position), 'effort': [0.0] * len(position)})


def _reference(writer, tk, y, frame='base_link', x=0.562):
    msg = _trajectory(tk, x, y)
    msg['header']['frame_id'] = frame
    writer.write_object('/controller/reference_trajectory', TRAJECTORY, msg)


def _foreign(y_desired):
    """Return an inject hook that adds a foreign participant's messages at some steps."""
    def inject(writer, k, tk, when):
        y = y_desired[k]
        if when == 'before':  # ahead of the graph's messages of the step
            if k == 100:  # the tester's case: a 3-joint state (the old analysis: 543 mm error)
                _joint_state(writer, tk, ['joint1', 'joint2', 'joint3'], [0.3, 1.2, 0.5])
            elif k == 150:
                _joint_state(writer, tk, ['shoulder', 'elbow'], [0.3, 1.2])
            elif k == 200:
                _joint_state(writer, tk, ['joint1', 'joint2'], [math.nan, 1.2])
            elif k == 120:
                _reference(writer, tk, y + 0.2)  # a 0.2 m jump: the guard's 'rate'
            elif k == 130:
                _reference(writer, tk, y, frame='tool0')
            elif k == 160:
                _reference(writer, tk + DT / 2, y)  # between two steps of the plant
        elif k == 140:  # after the graph's messages of the step
            _reference(writer, tk, y + 0.01)  # a second, different one: 'conflict'
        elif k == 170:
            writer.write_object('/controller/target_wrench', WRENCH, {
                'header': _header(tk), 'wrench': {'force': _vector(0.0), 'torque': _vector()}})
        elif k == 180:
            writer.write_object('/compensator/correction', 'geometry_msgs/msg/Vector3Stamped',
                                {'header': _header(tk), 'vector': _vector(0.4, -0.4)})
        elif k == 190:
            writer.write_object('/desired_trajectory', TRAJECTORY, _trajectory(tk, 0.56, y + 0.2))
        elif k == 210:  # the graph's own repeat of a step (a re-published step): not counted
            _reference(writer, tk, y)
    return inject


def test_foreign_messages_leave_the_metrics_unchanged(tmp_path):
    """A bag with foreign states and references gives exactly the clean bag's metrics."""
    t = np.arange(0, 601) * DT
    fx = step_response(t)
    y_desired = 0.1 * np.sin(2 * np.pi * 0.5 * t)
    phi = (0.01 * np.sin(t), -0.02 * np.cos(t))
    clean, dirty = tmp_path / 'clean.mcap', tmp_path / 'dirty.mcap'
    write_run(clean, t, fx, y_desired=y_desired, y_offset=0.001, phi=phi)
    write_run(dirty, t, fx, y_desired=y_desired, y_offset=0.001, phi=phi,
              inject=_foreign(y_desired))
    raw = read_bag(dirty)
    assert len(raw.messages['/joint_states']) == len(t) + 3
    assert len(raw.messages['/controller/reference_trajectory']) == len(t) + 5
    # The old analysis took the 3-joint state's joint1, joint2 as a tool position: far off.
    _, y_foreign = tool_position([[0.3, 1.2]])
    assert abs(y_foreign[0] - y_desired[100]) > 0.3
    clean_report = analyze_bag(clean)
    report = analyze_bag(dirty)
    assert report.metrics == clean_report.metrics
    assert clean_report.ignored == {} and clean_report.note == ''
    assert report.ignored == {
        '/joint_states': {'not_plant_joints': 2, 'non_finite': 1},
        '/controller/reference_trajectory': {'rate': 1, 'frame': 1, 'not_a_plant_step': 1,
                                             'conflict': 1},
        '/controller/target_wrench': {'conflict': 1},
        '/compensator/correction': {'conflict': 1},
        '/desired_trajectory': {'conflict': 1},
    }
    assert 'left out messages the graph did not use' in report.note
    assert '/joint_states 3 (non_finite 1, not_plant_joints 2)' in report.note
    assert report.to_dict()['ignored_messages'] == report.ignored
