"""The whole core is ROS-free: no module of nnref.core imports rclpy or ROS messages."""

import ast
import pathlib

import nnref.core

ROS_MODULES = ('rclpy', 'rosidl', 'builtin_interfaces', 'std_msgs', 'geometry_msgs',
               'sensor_msgs', 'trajectory_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
               'nnref.nodes')


def test_no_core_module_imports_ros():
    """Parse every module of nnref/core and check its imports."""
    core_dir = pathlib.Path(nnref.core.__file__).parent
    modules = sorted(core_dir.glob('*.py'))
    assert len(modules) >= 10
    for path in modules:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert not name.startswith(ROS_MODULES), f'{path.name} imports {name}'
