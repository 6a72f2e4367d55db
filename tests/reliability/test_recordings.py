"""A recording is complete or the script says it is not; none is replaced unasked.

Issue 19 item 2 (second half): every script that records checks its bag at the end, every
step 0 .. N-1 on every step topic of the nodes it started (``nnref.analysis.integrity``); a
missing step is one line naming the topic and its first missing steps, and exit 1. Before,
`cell.sh --record` said 'done' with exit 0 over a bag that lacked 1200 step-topic pairs.
Item 3: `demo.sh --output DIR` over a DIR with bags silently replaced them, its tables and its
logs; now it refuses without --overwrite (so does the benchmark), with one line, nothing
touched.
"""

import os
import signal
import subprocess
import time

import pytest

from nnref.analysis.integrity import missing_steps
from nnref.analysis.reader import read_bag
from nnref.lockstep.spec import graph

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
SCRIPTS = os.path.join(ROOT, 'scripts')


def _script(name, *args):
    return subprocess.Popen(['bash', os.path.join(SCRIPTS, name), *map(str, args)], cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=dict(os.environ))


def _finish(proc, timeout):
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    return proc.returncode, out, err


def _recorder_pid(bag):
    """Return the PID of the recorder process writing ``bag`` (from /proc, by its arguments)."""
    needle = f"output:='{bag}'".encode()
    for entry in os.listdir('/proc'):
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                cmdline = f.read()
        except (OSError, ValueError):
            continue
        if b'lib/nnref/recorder' in cmdline and needle in cmdline:
            return int(entry)
    return None


def _wait_for(path, text, timeout, proc):
    deadline = time.monotonic() + timeout
    while True:
        try:
            with open(path) as f:
                if text in f.read():
                    return
        except FileNotFoundError:
            pass
        assert proc.poll() is None, _finish(proc, 10)
        assert time.monotonic() < deadline, f'no {text!r} in {path} within {timeout} s'
        time.sleep(0.05)


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize('attempt', [1, 2])
def test_a_recorder_stalled_mid_run_fails_the_cell_naming_the_missing_steps(tmp_path, attempt):
    """The recorder SIGSTOPped for 4 s of a real-time run: the bag lacks steps, cell.sh says so.

    In real time the plant keeps the wall clock and does not wait for the recorder; what the
    writers' histories (keep-last 100) no longer hold when it resumes is lost. One line per step
    topic names its first missing steps; exit 1; the run itself completed. (In lockstep the
    plant paces the recorder and nothing is lost: tests/reliability/test_frozen_nodes.py.)
    """
    bag, logs = tmp_path / 'cell.mcap', tmp_path / 'logs'
    cell = _script('cell.sh', '--direct', '--realtime', '--scenario', 'nominal', '--duration',
                   '5', '--record', bag, '--logs', logs)
    try:
        _wait_for(logs / 'plant.log', 'starting:', 120, cell)
        time.sleep(0.5)
        pid = _recorder_pid(bag)
        assert pid is not None, 'no recorder process'
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(4.0)
        finally:
            os.kill(pid, signal.SIGCONT)
        status, out, err = _finish(cell, 200)
    finally:
        if cell.poll() is None:
            _finish(cell, 1)
    assert status == 1, out + err
    assert '[cell] done: finished 1000 steps' in out, out + err
    assert 'Traceback' not in out + err
    # The topics cell.sh checks: in real time only the plant's have a message every step.
    topics = graph('nominal', timing='realtime', compensator=False, record=str(bag),
                   overwrite=True).step_topics
    lacking = missing_steps(read_bag(str(bag)).messages, topics, 1000, 0.005)
    assert lacking, 'the stall lost nothing: no missing step to report'
    errors = [line for line in err.splitlines() if line.startswith('[cell] error:')]
    expected = []
    for topic, steps in lacking.items():
        first = ', '.join(map(str, steps[:5])) + (', ...' if len(steps) > 5 else '')
        expected.append(f'[cell] error: {bag}: {topic} misses {len(steps)} of 1000 steps '
                        f'(first: {first})')
    assert errors == expected, err
    print(f'stalled recorder: {", ".join(f"{t} {len(s)}" for t, s in lacking.items())} '
          'steps missing')


def _tree(directory):
    """Return {relative path: (bytes, mtime_ns)} of every file and directory under it."""
    tree = {}
    for root, dirs, files in os.walk(directory):
        for name in dirs + files:
            path = os.path.join(root, name)
            data = b'' if os.path.isdir(path) else open(path, 'rb').read()
            tree[os.path.relpath(path, directory)] = (data, os.stat(path).st_mtime_ns)
    return tree


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_no_script_replaces_a_recording_without_overwrite(tmp_path):
    """demo.sh and bench.sh over existing bags: one line, exit 2, nothing touched.

    With --overwrite the demo replaces them (bag, tables, logs).
    """
    demo_dir, bench_dir = tmp_path / 'demo', tmp_path / 'bench'
    (demo_dir / 'logs' / 'compensated').mkdir(parents=True)
    (demo_dir / 'compensated.mcap').write_bytes(b'an earlier recording')
    (demo_dir / 'results.md').write_text('earlier results\n')
    (demo_dir / 'logs' / 'compensated' / 'plant.log').write_text('earlier log\n')
    bench_dir.mkdir()
    (bench_dir / 'lockstep.mcap').write_bytes(b'an earlier benchmark bag')
    before = {d: _tree(d) for d in (demo_dir, bench_dir)}
    for script, directory, args in (
            ('demo.sh', demo_dir, ('--scenario', 'compensated', '--duration', '0.5')),
            ('bench.sh', bench_dir, ('--quick',))):
        status, out, err = _finish(_script(script, *args, '--output', directory), 120)
        lines = err.strip().splitlines()
        assert status == 2 and len(lines) == 1, (script, out, err)
        assert lines[0].startswith(f'[{script[:-3]}] error: {directory} already holds ') and \
            '--overwrite replaces' in lines[0], lines[0]
        assert _tree(directory) == before[directory], f'{script} touched {directory}'
    status, out, err = _finish(_script('demo.sh', '--scenario', 'compensated', '--duration',
                                       '0.5', '--output', demo_dir, '--overwrite'), 240)
    assert status == 0, out + err
    assert len(read_bag(str(demo_dir / 'compensated.mcap')).messages['/joint_states']) == 100
    assert 'earlier' not in (demo_dir / 'results.md').read_text()
    assert 'earlier log' not in (demo_dir / 'logs' / 'compensated' / 'plant.log').read_text()
