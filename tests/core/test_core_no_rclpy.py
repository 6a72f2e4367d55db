"""The core, the step protocol and the study are ROS-free: none of their modules imports ROS."""

import ast
import importlib
import pathlib

import pytest

ROS_MODULES = ('rclpy', 'rosidl', 'builtin_interfaces', 'std_msgs', 'geometry_msgs',
               'sensor_msgs', 'trajectory_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
               'nnref.nodes')


@pytest.mark.parametrize('package, at_least', [('nnref.core', 10), ('nnref.lockstep', 10),
                                               ('nnref.study', 8)])
def test_no_module_imports_ros(package, at_least):
    """Parse every module of the package and check its imports."""
    directory = pathlib.Path(importlib.import_module(package).__file__).parent
    modules = sorted(directory.glob('*.py'))
    assert len(modules) >= at_least
    for path in modules:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert not name.startswith(ROS_MODULES), f'{path.name} imports {name}'
