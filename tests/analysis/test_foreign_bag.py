"""Bags written by another rosbag2-format writer (rosbags, storage mcap) are analysed too."""

from conftest import DT, step_response
import numpy as np
import pytest

from nnref.analysis.report import analyze_bag


def test_rosbags_written_mcap(tmp_path):
    """A rosbag2 directory written by rosbags with MCAP storage: its .mcap file is read."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores

    store = get_typestore(Stores.ROS2_JAZZY)
    wrench_type = 'geometry_msgs/msg/WrenchStamped'
    Wrench = store.types[wrench_type]
    Vector3 = store.types['geometry_msgs/msg/Vector3']
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    t = np.arange(0, 400) * DT
    fx = step_response(t)
    bag_dir = tmp_path / 'rosbag2_run'
    with Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        force = writer.add_connection('/ft_sensor/wrench', wrench_type, typestore=store)
        target = writer.add_connection('/controller/target_wrench', wrench_type,
                                       typestore=store)
        for k, tk in enumerate(t):
            stamp_ns = int(round(tk * 1e9))
            header = Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
                            frame_id='base_link')
            zero = Vector3(x=0.0, y=0.0, z=0.0)
            for connection, value in ((force, fx[k]), (target, 20.0)):
                msg = Wrench(header=header, wrench=store.types['geometry_msgs/msg/Wrench'](
                    force=Vector3(x=float(value), y=0.0, z=0.0), torque=zero))
                writer.write(connection, stamp_ns, store.serialize_cdr(msg, wrench_type))
    (mcap_file,) = bag_dir.glob('*.mcap')
    report = analyze_bag(mcap_file)
    assert not report.truncated
    assert report.metrics.overshoot_percent == pytest.approx(37.2, abs=0.3)
    assert report.metrics.desired_force == 20.0
