"""Interrupted and huge studies (issue 19, item 6), each from a separate study process.

Before: Ctrl-C of scripts/study.sh on the LocalCluster gave exit 130 and a traceback from every
worker process; a rerun started over and left the stale partial table beside the new one; a
spec of 10,008,000 runs was still loading after 30 s at 1.4 GB, and Ctrl-C then gave a
KeyboardInterrupt traceback.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
from study_helpers import outputs, ROOT, study, TINY, write_spec

SLOW = TINY.replace('duration: 1.0', 'duration: 150.0').replace('seeds: [1, 2]',
                                                                'seeds: [1, 2, 3, 4]')
"""TINY with 150 s runs and 4 seeds: 112 runs, 72 simulations of 30,000 steps, about 40 s of CPU
on the fast path (long enough to be interrupted while it runs: with 10 s runs it ended within
the second the tests waits before the signal)."""
HUGE = """
name: huge
duration: 1.0
seeds: [1, 2]
methods:
  none: {compensator.mode: 'off'}
  network: {}
  slow: {compensator.network.learning_rates: [5.0e-4, 3.5e-4]}
conditions:
  - name: grid
    product: {wall_stiffness: {logspace: [1000, 50000, 1000]},
              desired_force: {linspace: [5, 50, 1000]}}
  - name: sweep
    sweep: {wall_stiffness: {logspace: [1000, 50000, 800]}}
"""
"""The issue's spec: 1,000,000 + 800 points x 2 seeds x (3 methods + 2 references) =
10,008,000 runs."""
BOUND_S = 10.0
"""Wall seconds a refusal may take here (the study command measured 1.2 s on the loaded 2-core
machine, 0.5 s of CPU); loose: the point is seconds, not minutes."""
PARTIAL = ('runs.partial.csv', 'runs.partial.jsonl')


@pytest.fixture(scope='module')
def uninterrupted(tmp_path_factory):
    """Run SLOW once, uninterrupted and serially; return (spec path, (runs.csv, summary.md))."""
    directory = tmp_path_factory.mktemp('uninterrupted')
    spec = write_spec(directory, SLOW, 'slow.yaml')
    done = study([spec, '--serial', '--no-figures', '--output', directory / 'out'],
                 timeout=300)
    assert done.returncode == 0, done.stderr
    return spec, outputs(directory / 'out')


def _interrupt(args, signum, group, wait_s=1.0):
    """Start scripts/study.sh ARGS, signal it once it simulates; return (status, stderr after).

    group: signal its whole process group (Ctrl-C in a terminal), else only the study process
    (`kill PID`). Returns the exit status, the lines it wrote after the signal, and all output.
    """
    proc = subprocess.Popen(['bash', str(ROOT / 'scripts' / 'study.sh'), *map(str, args)],
                            cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        before = []
        line = proc.stdout.readline()
        while '[study] [' not in line:  # the first progress line: simulations are running
            assert line, 'the study ended before it ran: ' + ''.join(before)
            before.append(line)
            line = proc.stdout.readline()
        before.append(line)
        time.sleep(wait_s)
        if group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        after, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    return proc.returncode, after, ''.join(before) + after


def _lines_after(text):
    """Return what was written after the signal, progress lines left out."""
    return [line for line in text.strip().splitlines() if not line.startswith('[study] [')]


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('signum, group', [(signal.SIGINT, True), (signal.SIGTERM, False),
                                           (signal.SIGTERM, True)],
                         ids=['ctrl-c', 'sigterm', 'sigterm-group'])
def test_an_interrupted_study_is_one_line_and_resumes_to_the_same_table(
        tmp_path, uninterrupted, signum, group):
    """Ctrl-C or SIGTERM on the LocalCluster: one line, partial files; --resume: same bytes.

    Interrupted twice (the second time while resuming), then resumed to its end: runs.csv and
    summary.md are those of the uninterrupted run, bit for bit, and no partial file is left.
    """
    spec, expected = uninterrupted
    out = tmp_path / 'out'
    args = [spec, '--output', out, '--workers', '2', '--no-figures']
    for extra in ([], ['--resume']):
        status, after, everything = _interrupt(args + extra, signum, group)
        assert status == 130, everything
        assert 'Traceback' not in everything and 'distributed.' not in everything, everything
        lines = _lines_after(after)
        assert len(lines) == 1, everything
        assert lines[0].startswith('study: interrupted after ') and \
            lines[0].endswith(' (--resume completes them)'), lines[0]
        kept = 'runs.partial.csv' if 'the finished runs are in' in lines[0] else \
            'runs.partial.jsonl'
        assert f'{out / kept} (--resume' in lines[0], lines[0]
        assert not (out / 'runs.csv').exists()
        assert (out / 'runs.partial.jsonl').exists()
    # A plain rerun would lose them: refused, nothing touched.
    journal = (out / 'runs.partial.jsonl').read_bytes()
    refused = study([spec, '--serial', '--no-figures', '--output', out])
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert 'holds the finished runs of an interrupted study' in refused.stderr
    assert (out / 'runs.partial.jsonl').read_bytes() == journal
    finished = len(journal.splitlines())
    done = study([spec, '--resume', '--workers', '2', '--no-figures', '--output', out],
                 timeout=300)
    assert done.returncode == 0, done.stderr
    assert f'resumed: {finished} finished before' in done.stderr
    assert outputs(out) == expected
    assert not any((out / name).exists() for name in PARTIAL)


def test_resume_without_partial_files_runs_the_whole_study(tmp_path):
    """--resume with nothing to resume runs everything (the same table as without it)."""
    spec = write_spec(tmp_path, TINY)
    plain = study([spec, '--serial', '--no-figures', '--only', 'base', '--output',
                   tmp_path / 'plain'])
    resumed = study([spec, '--serial', '--no-figures', '--only', 'base', '--resume',
                     '--output', tmp_path / 'resumed'])
    assert plain.returncode == 0 and resumed.returncode == 0, resumed.stderr
    assert 'resumed: 0 finished before' in resumed.stderr
    assert outputs(tmp_path / 'plain') == outputs(tmp_path / 'resumed')


@pytest.mark.timeout(120)
def test_a_study_above_the_run_cap_is_refused_at_once(tmp_path):
    """10,008,000 runs: one line, exit 2, in seconds, before any point is built."""
    spec = write_spec(tmp_path, HUGE)
    start = time.monotonic()
    done, peak = _run_measured([str(spec), '--serial', '--output', str(tmp_path / 'out')],
                               tmp_path)
    took = time.monotonic() - start
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        'study: error: the study has 10008000 runs, more than 100000 (--max-runs); the '
        "largest condition is conditions[0] 'grid': 1000000 points x 2 seeds x 5 runs")
    assert took < BOUND_S, took
    assert peak < 400, f'peak RSS {peak:.0f} MiB'  # of that process alone
    assert not (tmp_path / 'out').exists()
    small = subprocess.run(['bash', str(ROOT / 'scripts' / 'study.sh'),  # as the user types it
                            str(write_spec(tmp_path, TINY)), '--serial', '--max-runs', '55',
                            '--output', str(tmp_path / 'out')], capture_output=True, text=True,
                           timeout=90, stdin=subprocess.DEVNULL)
    assert small.returncode == 2 and small.stderr.strip().splitlines() == [
        'study: error: the study has 56 runs, more than 55 (--max-runs); the largest condition '
        "is conditions[2] 'noisy': 4 points x 2 seeds x 4 runs"], small.stderr
    only = study([write_spec(tmp_path, TINY), '--serial', '--max-runs', '55', '--only', 'base',
                  '--no-figures', '--output', tmp_path / 'only'])  # 8 runs: within the cap
    assert only.returncode == 0, only.stderr


MEASURED = """
import atexit, os, runpy, sys


def note():
    with open('/proc/self/status') as f:
        peak = next(line for line in f if line.startswith('VmHWM:')).split()[1]
    with open(os.environ['NNREF_TEST_PEAK'], 'w') as f:
        f.write(peak)


atexit.register(note)
sys.argv = ['nnref.study.cli', *sys.argv[1:]]
runpy.run_module('nnref.study.cli', run_name='__main__', alter_sys=True)
"""
"""``python -c MEASURED ARGS`` runs the study command and writes its peak RSS [kB] to the file
$NNREF_TEST_PEAK: VmHWM, the high-water mark of its own memory since its exec. (The rusage of
a child, RUSAGE_CHILDREN or wait4, counts the memory of the pytest process it was forked from:
593 MiB late in the suite, for a refusal that takes 38 MiB.)"""


def _run_measured(args, directory):
    """Run the study command with ``args``; return (CompletedProcess, its peak RSS in MiB)."""
    path = directory / 'peak_kb'
    done = subprocess.run([sys.executable, '-c', MEASURED, *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
                          env=dict(os.environ, NNREF_TEST_PEAK=str(path)))
    return done, int(path.read_text()) / 1024


@pytest.mark.timeout(120)
def test_ctrl_c_while_loading_a_huge_spec_is_one_line(tmp_path):
    """A spec that takes minutes to build (the cap raised): Ctrl-C is one line, exit 130."""
    spec = write_spec(tmp_path, HUGE)
    proc = subprocess.Popen([sys.executable, '-m', 'nnref.study.cli', str(spec), '--serial',
                             '--max-runs', '100000000', '--output', str(tmp_path / 'out')],
                            cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        time.sleep(4.0)  # imports done, the million points being built (> 30 s)
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == 130, err
    assert err.strip() == 'study: interrupted before any simulation ran', err
    assert not Path(tmp_path / 'out').exists()
