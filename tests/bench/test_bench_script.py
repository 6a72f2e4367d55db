"""scripts/bench.sh end to end (tiny sizes) and its handling of bad options."""

import json
import os
import pathlib
import subprocess

import pytest

from nnref.bench import report

ROOT = pathlib.Path(__file__).resolve().parents[2]
BENCH = ROOT / 'scripts' / 'bench.sh'


@pytest.mark.parametrize('args, expected', [
    (['--duration', 'abc'], '--duration must be a positive number'),
    (['--rt-sched', 'rr'], '--rt-sched needs fifo or other'),
    (['--repeats', '0'], '--repeats needs an integer >= 1'),
    (['--bogus'], "unknown option '--bogus'"),
])
def test_bad_options_give_one_line_and_exit_2(args, expected):
    """Bad options: one clear line, exit 2, nothing started."""
    result = subprocess.run(['bash', str(BENCH), *args], stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], result.stderr


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_quick_bench_writes_every_stage_and_the_bench_line(tmp_path):
    """--quick runs every stage, stops every process it started and ends with a BENCH line.

    The two-host stage runs where network namespaces can be made (root), else says why.
    """
    out = tmp_path / 'bench'
    env = dict(os.environ, NNREF_BENCH_DOMAIN=str(150 + os.getpid() % 50))
    result = subprocess.run(['bash', str(BENCH), '--quick', '--output', str(out)], cwd=ROOT,
                            stdin=subprocess.DEVNULL, capture_output=True, text=True,
                            timeout=400, env=env)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    # Under SCHED_FIFO (root) the graph is moved in the plant's 1 s start delay, before step 0.
    assert 'before the graph was on SCHED_FIFO' not in result.stderr, result.stderr[-3000:]
    last = result.stdout.strip().splitlines()[-1]
    assert report.BENCH_LINE.match(last), last
    values = dict(item.split('=') for item in last.split()[1:])
    for key in ('core_us', 'core_python_us', 'core_ratio', 'core_uncompensated_us', 'nn_us',
                'inproc_us', 'ratio', 'multiproc_rtf', 'rt_p99_ms'):
        assert 0.0 < float(values[key]) < 1e6, (key, last)
    assert int(values['rt_missed']) >= 0
    for name in ('core', 'graph', 'multiproc', 'multiproc_recorded', 'floor', 'rt', 'recorder'):
        assert (out / f'{name}.json').is_file(), name
    assert (out / 'report.md').read_text().strip().splitlines()[-1] == last
    rt = json.loads((out / 'rt.json').read_text())
    assert rt['plant_period_error_p99_ms'] is not None
    assert rt['bag_joint_states'] == rt['bag_joint_commands'] > 0  # nothing lost in the bag
    graph = json.loads((out / 'graph.json').read_text())
    keys = {'single_us', 'single_probe_us', 'events_us', 'events_probe_us', 'floor_us'}
    assert keys <= set(graph)
    two = json.loads((out / 'twohost.json').read_text())
    table = (out / 'report.md').read_text()
    if 'skipped' in two:
        assert two['skipped'] and f'not run: {two["skipped"]}' in table
    else:
        for mode in ('lockstep', 'realtime'):
            run = two[mode]
            assert run['a_to_b_bytes'] > 0 and run['b_to_a_bytes'] > 0, mode
            assert run['reference_latency_samples'] > 0 and not run['bag_truncated'], mode
            assert 0.0 < run['reference_latency_p50_ms'] <= run['reference_latency_p99_ms']
        assert two['lockstep']['max_tau_difference'] <= 1e-9
        assert 'two hosts, real time: reference latency' in table
    memory = (out / 'memory.txt').read_text()
    for phase in ('lockstep', 'lockstep-recorded', 'realtime', 'recorder'):
        assert f'{phase} plant' in memory or f'{phase} recorder' in memory, phase
    left = subprocess.run(['pgrep', '-f', str(out)], capture_output=True, text=True)
    assert left.stdout.strip() == '', f'processes left behind: {left.stdout}'
