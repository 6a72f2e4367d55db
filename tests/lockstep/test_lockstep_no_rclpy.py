"""The step protocol is ROS-free: no module imports ROS, and its tests run without rclpy."""

import ast
import os
import pathlib
import subprocess
import sys

import nnref.lockstep

ROS_MODULES = ('rclpy', 'rosidl', 'builtin_interfaces', 'std_msgs', 'geometry_msgs',
               'sensor_msgs', 'trajectory_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
               'nnref.nodes')
HERE = pathlib.Path(__file__).resolve().parent


def test_no_module_imports_ros():
    """Parse every module of nnref.lockstep and check its imports (module level and local)."""
    modules = sorted(pathlib.Path(nnref.lockstep.__file__).parent.glob('*.py'))
    assert len(modules) >= 10
    for path in modules:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert not name.startswith(ROS_MODULES), f'{path.name} imports {name}'


def test_the_protocol_tests_pass_where_rclpy_cannot_be_imported():
    """Run this folder's other tests with ``import rclpy`` made to fail."""
    tests = sorted(str(p) for p in HERE.glob('test_lockstep_*.py'))
    tests.remove(__file__)
    code = ('import sys\n'
            "sys.modules['rclpy'] = None  # any import of rclpy raises ImportError\n"
            'import pytest\n'
            f"sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', *{tests!r}]))\n")
    env = dict(os.environ)
    done = subprocess.run([sys.executable, '-c', code], env=env, cwd=HERE.parents[1],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert ' passed' in done.stdout and 'rclpy' not in done.stdout, done.stdout[-2000:]
