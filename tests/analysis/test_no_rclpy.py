"""The analysis (and the bag writer it shares) must work without rclpy."""

import os
import subprocess
import sys


def test_analysis_does_not_import_rclpy(step_bag):
    """Importing and running the analysis leaves rclpy unimported."""
    src = os.path.join(os.path.dirname(__file__), '..', '..', 'src', 'nnref')
    code = (
        'import sys\n'
        'from nnref.analysis import cli, figures, metrics, reader, report, signals\n'
        'from nnref.bag import writer\n'
        f'report.analyze_bag({str(step_bag)!r})\n'
        'assert "rclpy" not in sys.modules, "rclpy imported"\n'
    )
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [os.path.abspath(src),
                                                      env.get('PYTHONPATH')]))
    result = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
