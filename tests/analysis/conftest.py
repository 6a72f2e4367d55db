"""Synthetic runs written to MCAP with the project's writer (no ROS graph needed)."""

import numpy as np
import pytest

DT = 0.005
L1 = L2 = 0.4


def inverse_kinematics(x, y):
    """Return joint angles (elbow down) that put the tool at (x, y)."""
    c2 = (x ** 2 + y ** 2 - L1 ** 2 - L2 ** 2) / (2 * L1 * L2)
    q2 = np.arccos(np.clip(c2, -1.0, 1.0))
    q1 = np.arctan2(y, x) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    return q1, q2


def _header(t):
    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': 'base_link'}


def _vector(x=0.0, y=0.0, z=0.0):
    return {'x': float(x), 'y': float(y), 'z': float(z)}


def _trajectory(t, x, y):
    zero = {'linear': _vector(), 'angular': _vector()}
    return {'header': _header(t), 'joint_names': ['tool'], 'points': [{
        'transforms': [{'translation': _vector(x, y), 'rotation': {
            'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}],
        'velocities': [zero], 'accelerations': [zero],
        'time_from_start': {'sec': 0, 'nanosec': 0}}]}


def write_run(path, t, fx, *, fd=20.0, y_desired=None, y_offset=0.0, x_tool=0.55,
              phi=None, include_target=True, chunk_size=256 * 1024, finish=True, inject=None):
    """Write a synthetic run; return the BagWriter (finished unless finish=False).

    inject(writer, k, t_k, when) is called before ('before') and after ('after') the
    messages of each step k (to add foreign messages).
    """
    from nnref.bag.writer import BagWriter

    writer = BagWriter(str(path), chunk_size=chunk_size)
    for k, tk in enumerate(t):
        if inject is not None:
            inject(writer, k, tk, 'before')
        header = _header(tk)
        writer.write_object('/ft_sensor/wrench', 'geometry_msgs/msg/WrenchStamped', {
            'header': header, 'wrench': {'force': _vector(fx[k]), 'torque': _vector()}})
        if include_target:
            writer.write_object('/controller/target_wrench', 'geometry_msgs/msg/WrenchStamped',
                                {'header': header,
                                 'wrench': {'force': _vector(fd), 'torque': _vector()}})
        if y_desired is not None:
            q1, q2 = inverse_kinematics(x_tool, y_desired[k] - y_offset)
            writer.write_object('/joint_states', 'sensor_msgs/msg/JointState', {
                'header': header, 'name': ['joint1', 'joint2'], 'position': [q1, q2],
                'velocity': [0.0, 0.0], 'effort': [0.0, 0.0]})
            writer.write_object('/desired_trajectory',
                                'trajectory_msgs/msg/MultiDOFJointTrajectory',
                                _trajectory(tk, 0.56, y_desired[k]))
            writer.write_object('/controller/reference_trajectory',
                                'trajectory_msgs/msg/MultiDOFJointTrajectory',
                                _trajectory(tk, 0.562, y_desired[k]))
        if phi is not None:
            writer.write_object('/compensator/correction', 'geometry_msgs/msg/Vector3Stamped',
                                {'header': header, 'vector': _vector(phi[0][k], phi[1][k])})
        if inject is not None:
            inject(writer, k, tk, 'after')
    if finish:
        writer.finish()
    return writer


def step_response(t, *, fd=20.0, t_contact=0.13, zeta=0.3, omega=30.0):
    """Second-order step response of the contact force starting at t_contact."""
    tau = np.clip(np.asarray(t) - t_contact, 0.0, None)
    root = np.sqrt(1 - zeta ** 2)
    phase = np.arccos(zeta)
    f = fd * (1 - np.exp(-zeta * omega * tau) / root * np.sin(omega * root * tau + phase))
    return np.where(np.asarray(t) >= t_contact, f, 0.0)


@pytest.fixture
def step_bag(tmp_path):
    """Write a 3 s second-order step response, y tracking off by 1 mm, NN corrections."""
    t = np.arange(0, 601) * DT
    fx = step_response(t)
    y_desired = 0.1 * np.sin(2 * np.pi * 0.5 * t)
    phi = (0.01 * np.sin(t), -0.02 * np.cos(t))
    path = tmp_path / 'step.mcap'
    write_run(path, t, fx, y_desired=y_desired, y_offset=0.001, phi=phi)
    return path
