"""The step protocol's tests run without rclpy (its imports: tests/core/test_core_no_rclpy.py)."""

import os
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent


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
