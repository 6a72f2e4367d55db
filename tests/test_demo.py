"""The demo script runs its scenarios as separate processes and leaves bags."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

from nnref.analysis.reader import read_bag
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate
from nnref.lockstep.spec import DEMO_SCENARIOS

ROOT = pathlib.Path(__file__).resolve().parents[1]
STEP_TOPICS = ('/joint_states', '/ft_sensor/wrench', '/controller/reference_trajectory',
               '/controller/target_wrench', '/controller/joint_command')


def _nnref_processes():
    out = subprocess.run(['ps', '-eo', 'pid=,args='], capture_output=True, text=True,
                         check=True).stdout
    mine = f'{ROOT}/ros2_ws/install/nnref/lib/nnref/'
    return {line.split(None, 1)[0] for line in out.splitlines() if mine in line}


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_demo_runs_all_scenarios_and_records_every_step(tmp_path):
    """scripts/demo.sh --duration 1: five clean runs, complete bags, metrics, claims, figures."""
    before = _nnref_processes()
    result = subprocess.run(
        ['bash', str(ROOT / 'scripts' / 'demo.sh'), '--duration', '1.0', '--output',
         str(tmp_path)], stdin=subprocess.DEVNULL, capture_output=True, text=True,
        timeout=380, env=dict(os.environ))
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert _nnref_processes() <= before, 'the demo left node processes behind'
    steps = 200
    for name in DEMO_SCENARIOS:
        bag = read_bag(str(tmp_path / f'{name}.mcap'))
        assert not bag.truncated
        for topic in STEP_TOPICS:
            assert len(bag.messages[topic]) == steps, (name, topic)
        expected = steps if name.endswith('compensated') else 0
        assert len(bag.messages.get('/compensator/correction', [])) == expected
        assert len(bag.messages.get('/desired_trajectory', [])) == expected
        # Separate processes in lockstep reproduce the ROS-free closed loop exactly.
        core = simulate(scenario(name), 1.0)
        force = np.array([m.wrench.force.x for _, m in bag.messages['/ft_sensor/wrench']])
        tau = np.array([list(m.effort) for _, m in bag.messages['/controller/joint_command']])
        assert np.max(np.abs(force - core.force[:, 0])) <= 1e-9, name
        assert np.max(np.abs(tau - core.tau)) <= 1e-9, name
        logs = tmp_path / 'logs' / name
        assert {p.name for p in logs.glob('*.log')} >= {'plant.log', 'controller.log',
                                                       'trajectory.log', 'recorder.log'}
    metrics = json.loads((tmp_path / 'metrics.json').read_text())
    by_label = {b['label']: b['metrics'] for b in metrics['bags']}
    assert set(by_label) == set(DEMO_SCENARIOS)
    assert 0.10 <= by_label['nominal']['first_contact_time'] <= 0.16
    for name in ('force_tracking', 'x_position', 'y_tracking', 'nn_correction_force',
                 'nn_correction_position'):
        for sub in ('', 'harsh'):
            assert (tmp_path / 'figures' / sub / f'{name}.png').stat().st_size > 10_000
    assert 'force RMS err last 1 s' in (tmp_path / 'results.md').read_text()
    assert 'unknown_model' in (tmp_path / 'claims.md').read_text()
    assert 'unknown_model_compensated finished 1.0 s of sim time' in result.stdout


def test_demo_rejects_bad_options():
    """Bad options: one clear line, exit 2, nothing started."""
    for args, expected in ((['--duration', 'abc'], '--duration must be a positive number'),
                           (['--scenario', 'bogus'], "unknown scenario 'bogus'"),
                           (['--frobnicate'], "unknown option '--frobnicate'"),
                           (['--fifo'], '--fifo needs --realtime')):
        result = subprocess.run(['bash', str(ROOT / 'scripts' / 'demo.sh'), *args],
                                stdin=subprocess.DEVNULL, capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and expected in lines[0], result.stderr


@pytest.mark.slow
@pytest.mark.timeout(200)
def test_sigint_to_the_demo_stops_everything_and_finalizes_the_bag(tmp_path):
    """Ctrl-C during a run: every process stops, the bag of the running scenario is final."""
    import signal
    import time

    before = _nnref_processes()
    demo = subprocess.Popen(
        ['bash', str(ROOT / 'scripts' / 'demo.sh'), '--duration', '600', '--scenario',
         'compensated', '--output', str(tmp_path)], stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ),
        start_new_session=True)
    try:
        plant_log = tmp_path / 'logs' / 'compensated' / 'plant.log'
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if plant_log.exists() and 'sim time 1.00 s' in plant_log.read_text():
                break
            assert demo.poll() is None, demo.stdout.read()
            time.sleep(0.2)
        else:
            pytest.fail('the compensated run did not reach 1 s of sim time')
        demo.send_signal(signal.SIGINT)
        out, _ = demo.communicate(timeout=60)
    finally:
        if demo.poll() is None:
            os.killpg(demo.pid, signal.SIGKILL)
            demo.wait(timeout=10)
    assert demo.returncode == 130, out
    assert 'interrupted' in out
    assert _nnref_processes() <= before, 'processes left behind after Ctrl-C'
    bag = read_bag(str(tmp_path / 'compensated.mcap'))
    assert not bag.truncated
    assert len(bag.messages['/ft_sensor/wrench']) >= 200
