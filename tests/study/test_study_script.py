"""scripts/study.sh: sets up, then runs `ros2 run nnref study` with the arguments."""

import csv
import subprocess

import pytest
from study_helpers import ROOT, TINY, write_spec


def _script(args, cwd, timeout=400):
    return subprocess.run(['bash', str(ROOT / 'scripts' / 'study.sh'), *map(str, args)],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.mark.slow
@pytest.mark.timeout(450)
def test_study_script_runs_a_spec_given_relative_to_the_caller(tmp_path):
    """Relative paths are the caller's; the table lands in --output."""
    write_spec(tmp_path, TINY, 'tiny.yaml')
    result = _script(['tiny.yaml', '--serial', '--no-figures', '--only', 'base', '--output',
                      'out'], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    with open(tmp_path / 'out' / 'runs.csv', encoding='utf-8') as f:
        assert len(list(csv.DictReader(f))) == 2 * 4
    assert 'serially in this process' in result.stderr


@pytest.mark.timeout(120)
def test_study_script_without_a_spec(tmp_path):
    """No spec: one line, exit 2; a bad spec: the study's one line, exit 2."""
    result = _script([], cwd=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    bad = write_spec(tmp_path, 'methods: {a: {}}\nconditions: [{name: x, sweep: {nope: [1]}}]\n')
    result = _script([bad], cwd=tmp_path, timeout=110)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines()[-1] == (
        'study: error: conditions[0].sweep.nope: no such factor or parameter')
