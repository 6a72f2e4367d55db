"""Runs of a study: what is measured, failures as rows, identical runs simulated once."""

import csv
import dataclasses
from dataclasses import replace
import json
import re

import numpy as np
import pytest
from study_helpers import study, TINY, write_spec

from nnref.analysis.metrics import compute_metrics
from nnref.analysis.signals import signals_from_simulation
from nnref.core.friction import JointFriction
from nnref.core.scenarios import scenario, with_factors
from nnref.core.simulation import simulate
from nnref.study.measures import measure, run_simulation
from nnref.study.plan import plan_runs, reference_scenario, unique_simulations
from nnref.study.spec import parse_spec

FAILING = """
duration: 1.0
methods:
  network: {compensator.method: network}
conditions:
  - name: unreachable
    description: the robot starts outside its workspace (the plant raises)
    set: {y_centre: 2.0}
  - name: diverging
    description: tracker gains 100 times the stable bound (the correction saturates at once)
    set: {compensator.learning.tracker_gains: [1.0, 1.0]}
  - name: fine
"""


def _rows(path):
    with open(path, encoding='utf-8', newline='') as f:
        return list(csv.DictReader(f))


@pytest.mark.timeout(180)
def test_raising_and_diverging_runs_are_rows_with_their_reason(tmp_path):
    """A run that raises and one whose network diverges are rows; the study completes."""
    out = tmp_path / 'out'
    result = study([write_spec(tmp_path, FAILING), '--serial', '--output', out, '--worst', '1'])
    assert result.returncode == 0, result.stderr
    rows = {r['run_id']: r for r in _rows(out / 'runs.csv')}
    assert len(rows) == 3 * 3
    for name in ('network', 'uncompensated', 'nominal'):
        raised = rows[f'unreachable/p000/s1/{name}']
        assert raised['status'] == 'error'
        assert raised['error'] == ('ValueError: tool position (0.48, 2.0) is outside the '
                                   'reachable workspace')
    assert rows['unreachable/p000/s1/network']['verdict'] == 'error'
    diverged = rows['diverging/p000/s1/network']
    assert diverged['status'] == 'ok' and int(diverged['divergence_trips']) >= 1
    assert diverged['divergence_reason'] and float(diverged['first_divergence_s']) < 0.2
    assert diverged['verdict'] == 'fail' and 'diverged' in diverged['failed'].split()
    assert rows['fine/p000/s1/network']['status'] == 'ok'
    summary = (out / 'summary.md').read_text()
    assert '| unreachable | compensated, y_centre=2.0 | - | 1 x 1 | error 1/1 |' in summary
    assert 'ValueError: tool position (0.48, 2.0)' in summary
    assert (out / 'figures' / 'worst_network.png').stat().st_size > 10_000


def test_measures_are_the_bag_metrics_of_the_true_force():
    """The force metrics are compute_metrics on the noise-free force; y on the tool."""
    s = with_factors(scenario('compensated'), {'noise_std': 0.5, 'sensor_bias': 0.3})
    result = simulate(s, 2.0)
    row = measure(result, 2.0)
    true = compute_metrics(signals_from_simulation(
        dataclasses.replace(result, force=result.true_force), False))
    measured = compute_metrics(signals_from_simulation(result, False))
    assert row['force_rms_last_1s_N'] == true.force_rms_error_last_second
    assert row['measured_force_rms_last_1s_N'] == measured.force_rms_error_last_second
    assert row['measured_force_rms_last_1s_N'] != row['force_rms_last_1s_N']
    assert row['y_rms_after_0_5s_m'] == true.y_rms_error_after_0_5
    assert row['y_rms_after_0_5s_m'] == measured.y_rms_error_after_0_5
    first = result.outcome.first_contact
    window = (result.t >= first) & (result.t <= first + 0.5)
    assert row['first_contact_peak_N'] == float(np.max(result.true_force[window, 0]))
    assert row['force_rms_w0_N'] is None  # a short run has no 10 s windows


@pytest.mark.timeout(120)
def test_windows_of_a_long_run():
    """On a run of 20 s or more: the RMS errors of each 10 s window."""
    result = simulate(scenario('uncertain'), 30.0)
    row, _ = run_simulation((scenario('uncertain'), 30.0))
    t = result.t
    error = result.true_force[:, 0] - result.desired_force
    y_error = result.desired[:, 1] - result.tool[:, 1]
    for i in range(3):
        window = (t >= 10.0 * i) & (t < 10.0 * (i + 1))
        assert row[f'force_rms_w{i}_N'] == pytest.approx(
            np.sqrt(np.mean(error[window] ** 2)), rel=1e-12)
        assert row[f'y_rms_w{i}_m'] == pytest.approx(np.sqrt(np.mean(y_error[window] ** 2)),
                                                     rel=1e-9)
    assert row['force_rms_w3_N'] is None


def test_a_changing_desired_force_is_judged_from_half_a_second_after_each_change():
    """F_d steps at 2, 3, 4 s: the last second's force error leaves out 4.0-4.5 s."""
    s = with_factors(scenario('uncertain'), {'force_profile': 'steps'})
    result = simulate(s, 5.0)
    row = measure(result, 5.0)
    t = result.t
    error = result.true_force[:, 0] - result.desired_force
    change = t[np.flatnonzero(np.diff(result.desired_force))[-1] + 1]
    assert change == 4.0
    settled_part = (t >= t[-1] - 1.0) & ~((t >= change) & (t < change + 0.5))
    assert row['force_rms_last_1s_N'] == np.sqrt(np.mean(error[settled_part] ** 2))
    whole = np.sqrt(np.mean(error[t >= 4.0] ** 2))
    assert whole > 1.3 * row['force_rms_last_1s_N']  # the step's transient is left out


def test_reference_runs():
    """uncompensated: no compensator; nominal: the plant's own rigid-body model, no friction."""
    s = with_factors(scenario('unknown_model_compensated'), {'wall_stiffness': 2000.0})
    plain = reference_scenario(s, 'uncompensated')
    exact = reference_scenario(s, 'nominal')
    assert plain.compensator is None and plain.controller == s.controller
    assert plain.plant == s.plant and plain.task == s.task
    model = exact.controller.model
    assert (model.kind, model.inertia_scale, model.bias_scale) == ('rigid_body', 1.0, 1.0)
    assert model.rigid_body == s.plant.arm
    assert exact.plant == replace(s.plant, friction=JointFriction())
    assert s.plant.friction != JointFriction()


def test_identical_runs_are_simulated_once_and_the_seed_of_a_silent_sensor_changes_nothing():
    """Reference runs of a noise-free point are one simulation for all seeds.

    (They are bit for bit the same run.) With noise every seed is its own.
    """
    spec = parse_spec({'methods': {'network': {}}, 'seeds': [1, 2, 3], 'duration': 1.0,
                       'conditions': [{'name': 'quiet'},
                                      {'name': 'noisy', 'set': {'noise_std': 0.5}}]})
    runs = plan_runs(spec)
    tasks, keys = unique_simulations(runs)
    by = {(r.condition, r.method): set() for r in runs}
    for r, k in zip(runs, keys):
        by[(r.condition, r.method)].add(k)
    assert len(by[('quiet', 'uncompensated')]) == 1 and len(by[('quiet', 'nominal')]) == 1
    assert len(by[('quiet', 'network')]) == 3  # the seed sets the network's weights
    assert len(by[('noisy', 'uncompensated')]) == 3
    assert len(tasks) == 2 + 3 + 3 * 3
    one, five = (simulate(reference_scenario(with_factors(scenario('compensated'),
                                                          {'seed': seed}), 'uncompensated'), 1.0)
                 for seed in (1, 5))
    assert np.array_equal(one.tau, five.tau) and np.array_equal(one.force, five.force)


@pytest.mark.timeout(180)
def test_outputs_of_a_study(tmp_path):
    """runs.csv (every run, full precision), summary.md, the figures, timing.json."""
    out = tmp_path / 'out'
    result = study([write_spec(tmp_path, TINY), '--serial', '--output', out])
    assert result.returncode == 0, result.stderr
    rows = _rows(out / 'runs.csv')
    assert len(rows) == 7 * 2 * 4
    assert [r['run_id'] for r in rows[:4]] == ['base/p000/s1/none', 'base/p000/s1/network',
                                               'base/p000/s1/uncompensated',
                                               'base/p000/s1/nominal']
    first = rows[1]
    assert float(first['force_rms_last_1s_N']) > 0 and repr(float(
        first['force_rms_last_1s_N'])) == first['force_rms_last_1s_N']
    assert {r['wall_stiffness'] for r in rows if r['condition'] == 'stiffness'} == {
        '2000.0', '50000.0'}
    assert {r['verdict'] for r in rows if r['role'] == 'reference'} == {''}
    assert {r['verdict'] for r in rows if r['role'] == 'method'} <= {'pass', 'fail'}
    summary = (out / 'summary.md').read_text()
    for name in ('base', 'stiffness', 'noisy'):
        assert f'| {name} | compensated |' in summary and f'### {name}' in summary
    figures = sorted(p.name for p in (out / 'figures').iterdir())
    assert figures == ['map_base.png', 'map_noisy.png', 'map_stiffness.png', 'overview.png',
                       'worst_network.png', 'worst_none.png']
    timing = json.loads((out / 'timing.json').read_text())
    assert timing['runs'] == 56 and timing['simulations'] < 56 and timing['wall_s'] > 0
    assert timing['steps'] > 0 and timing['cpu_us_per_step'] > 0.0
    assert timing['fused_simulations'] == timing['simulations']  # every law has a kernel
    assert '[study] [' in result.stderr and '56 runs' in result.stderr
    assert result.stdout.startswith('| condition | setting | varies |')
    only = study([write_spec(tmp_path, TINY), '--serial', '--output', tmp_path / 'only',
                  '--only', 'stiffness', '--no-figures'])
    assert only.returncode == 0, only.stderr
    assert {r['condition'] for r in _rows(tmp_path / 'only' / 'runs.csv')} == {'stiffness'}
    assert not any((tmp_path / 'only' / 'figures').iterdir())


def test_progress_counts_work_not_items():
    """The percentage weighs each item by its work (a 180 s run is not a 5 s run)."""
    import io

    from nnref.study.runner import Progress

    stream = io.StringIO()
    progress = Progress({'long': 180.0, 'short': 20.0}, stream=stream, every=0.0)
    progress.update('long')
    progress.update('short', failed=True)
    first, second = stream.getvalue().splitlines()
    assert '1/2 simulations  90%' in first and '0 errors' in first
    assert '2/2 simulations 100%' in second and '0:00 left, 1 errors' in second


@pytest.mark.timeout(180)
def test_sigterm_keeps_the_finished_runs(tmp_path):
    """SIGTERM mid-study: exit 130, one line, the finished runs (with their references) kept."""
    import signal
    import subprocess
    import sys
    import time

    from study_helpers import ROOT

    spec = write_spec(tmp_path, TINY.replace('seeds: [1, 2]', 'seeds: [1, 2, 3, 4, 5, 6]')
                      .replace('duration: 1.0', 'duration: 20.0'))
    out = tmp_path / 'out'
    run = subprocess.Popen([sys.executable, '-m', 'nnref.study.cli', str(spec), '--serial',
                            '--output', str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        line = run.stderr.readline()
        while '[study] [' not in line:  # the first progress line: simulations are running
            assert line, 'the study ended before it ran'
            line = run.stderr.readline()
        # Stop at about a third of the study, however fast this machine runs it: the first
        # progress line (one simulation done) estimates the time left.
        minutes, seconds = re.search(r'(\d+):(\d\d) left', line).groups()
        time.sleep(max(0.3, (60 * int(minutes) + int(seconds)) / 3))
        run.send_signal(signal.SIGTERM)
        _, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate()
    assert run.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith('study: interrupted after ') and 'Traceback' not in err, err
    assert not (out / 'runs.csv').exists()
    rows = _rows(out / 'runs.partial.csv')
    assert rows and len(rows) < 7 * 6 * 4
    assert {r['status'] for r in rows} == {'ok'}
    groups = {}
    for r in rows:
        groups.setdefault((r['condition'], r['point'], r['seed']), set()).add(r['method'])
    assert all({'uncompensated', 'nominal'} <= methods for methods in groups.values())
    assert all(r['verdict'] in ('pass', 'fail') for r in rows if r['role'] == 'method')
