"""A study runs without ROS: rclpy is never imported."""

import subprocess
import sys

import pytest
from study_helpers import ROOT, TINY, write_spec


@pytest.mark.timeout(180)
def test_a_study_does_not_import_rclpy(tmp_path):
    """Run a small study with figures in a fresh interpreter; rclpy stays unimported."""
    spec = write_spec(tmp_path, TINY)
    code = (
        'import sys\n'
        'from nnref.study.cli import main\n'
        f'code = main([{str(spec)!r}, "--serial", "--only", "base", "--output", '
        f'{str(tmp_path / "out")!r}])\n'
        'assert code == 0, code\n'
        'assert "rclpy" not in sys.modules, "rclpy imported"\n'
        'assert "matplotlib" in sys.modules\n'
    )
    result = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                            text=True, timeout=150, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / 'out' / 'figures' / 'overview.png').exists()
