"""The baseline learner (ARS), its command line and scripts/train.sh."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

from nnref.core.laws.policy import load_policy
from nnref.gym.ars import ArsConfig, train
from nnref.gym.cli import main
from nnref.study.runner import SerialExecutor

ROOT = pathlib.Path(__file__).resolve().parents[2]
QUICK = dict(iterations=2, directions=2, top=1)


def test_ars_improves_on_no_compensation_and_is_deterministic():
    """Two iterations beat the zero policy; the same seed gives the same policy."""
    config = ArsConfig(**QUICK)
    runs = []
    for _ in range(2):
        with SerialExecutor() as executor:
            runs.append(train(config, executor, {'duration': 1.0}))
    a, b = runs
    assert np.array_equal(a.policy.parameters(), b.policy.parameters())
    assert a.curve[-1][2] > a.zero_return  # better than no compensation
    assert np.any(a.policy.parameters() != 0.0)


def test_ars_config_is_validated():
    """A top beyond the directions, a negative step: one-line errors."""
    with pytest.raises(ValueError, match='top = 3 exceeds directions = 2'):
        ArsConfig(directions=2, top=3)
    with pytest.raises(ValueError, match='step_size'):
        ArsConfig(step_size=-1.0)


def test_train_command_writes_the_policy_and_the_curve(tmp_path, capsys):
    """`python -m nnref.gym.cli train`: policy.json (loadable) and training.csv."""
    assert main(['train', '--output', str(tmp_path), '--iterations', '1', '--directions', '1',
                 '--top', '1', '--serial', '--hidden', '4']) == 0
    policy = load_policy(tmp_path / 'policy.json')
    assert policy.sizes == [16, 4, 2]
    lines = (tmp_path / 'training.csv').read_text().splitlines()
    assert lines[0] == 'iteration,return,best_return,elapsed_s' and len(lines) == 3
    assert '1/1 iterations' in capsys.readouterr().err


@pytest.mark.parametrize('args, message', [
    (['train', '--output', '/tmp/x', '--iterations', '0', '--serial'], 'iterations'),
    (['train', '--output', '/tmp/x', '--hidden', 'a'], 'widths'),
    (['check', '/nonexistent.mcap', '/nonexistent.json'], '/nonexistent'),
])
def test_command_errors_are_one_line(args, message, capsys):
    """Bad options and files: one line on stderr, exit 2."""
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    err = capsys.readouterr().err.strip()
    assert exit_info.value.code == 2 and message in err and '\n' not in err


def test_train_script_help_and_errors():
    """scripts/train.sh --help prints its header; a bad option is one line and exit 2."""
    script = str(ROOT / 'scripts' / 'train.sh')
    done = subprocess.run(['bash', script, '--help'], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 0 and 'augmented random search' in done.stdout
    for args, message in ((['--iterations', 'x'], 'whole number'),
                          (['--bogus'], "unknown option '--bogus'"),
                          (['--publish', '--no-compare'], 'needs the comparison')):
        done = subprocess.run(['bash', script, *args], capture_output=True, text=True,
                              timeout=30)
        assert done.returncode == 2 and message in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1


def test_the_scripts_take_a_policy_file(tmp_path):
    """demo.sh and compensator.sh --policy: a missing file, a cell without compensator."""
    policy = tmp_path / 'p.json'
    policy.write_text('{}')
    for args, message in (
            (['demo.sh', '--policy', str(tmp_path / 'none.json')], 'existing policy file'),
            (['compensator.sh', '--policy', str(tmp_path / 'none.json')],
             'existing policy file'),
            (['demo.sh', '--scenario', 'uncertain', '--policy', str(policy)],
             "'uncertain' runs no compensator")):
        done = subprocess.run(['bash', str(ROOT / 'scripts' / args[0]), *args[1:]],
                              stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=120, env=dict(os.environ))
        assert done.returncode == 2 and message in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_train_script_trains_saves_and_deploys_into_the_lockstep_graph(tmp_path):
    """scripts/train.sh: a short training, the graph as processes with it, the bag = the env."""
    done = subprocess.run(['bash', str(ROOT / 'scripts' / 'train.sh'), '--iterations', '1',
                           '--serial', '--no-compare', '--output', str(tmp_path)],
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=880, env=dict(os.environ))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert 'equals the env rollout' in done.stderr
    assert (tmp_path / 'policy.png').exists()
    assert np.any(load_policy(tmp_path / 'policy.json').parameters() != 0.0)  # it learned
    bag = tmp_path / 'deploy' / 'compensated.mcap'
    # The check is not trivially true: another policy's rollout differs from the bag.
    other = tmp_path / 'other.json'
    policy = load_policy(tmp_path / 'policy.json')
    from nnref.core.laws.policy import save_policy

    save_policy(other, policy.with_parameters(policy.parameters() + 0.1))
    assert main(['check', str(bag), str(tmp_path / 'policy.json')]) == 0
    assert main(['check', str(bag), str(other)]) == 1
