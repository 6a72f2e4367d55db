"""The policy law: a saved policy is the compensator's law, in the core and in the graph."""

import json
import os
import subprocess

import numpy as np
import pytest

from nnref.core.laws.policy import load_policy, observation_names, Policy, save_policy
from nnref.core.scenarios import scenario, with_factors
from nnref.core.simulation import simulate
from nnref.core.state_files import StateFileError
from nnref.gym.cli import compare, env_rollout

FIELDS = ('q', 'qd', 'force', 'desired', 'reference', 'desired_force', 'tau', 'phi')


def _policy(hidden=(), seed=0, scale=0.3):
    """Return a policy of random weights that compensates visibly and stays in the envelope."""
    rng = np.random.default_rng(seed)
    zero = Policy.zeros(hidden, action_scale=(0.02, 0.05))
    return zero.with_parameters(scale * rng.standard_normal(zero.parameters().size))


def _policy_scenario(path, duration_preset='compensated'):
    return with_factors(scenario(duration_preset), {'compensator.method': 'policy',
                                                    'compensator.policy.path': str(path)})


@pytest.mark.parametrize('hidden', [(), (8,)])
def test_policy_law_in_the_core_equals_the_env_rollout(tmp_path, hidden):
    """simulate() with method 'policy' is the env's rollout of that policy, bit for bit."""
    policy = _policy(hidden)
    path = tmp_path / 'policy.json'
    save_policy(path, policy)
    env = env_rollout(load_policy(path), 300)
    core = simulate(_policy_scenario(path), 1.5)
    for name in FIELDS:
        assert np.array_equal(getattr(env, name), getattr(core, name)), name
    assert np.abs(core.phi).max() > 1e-3  # the policy acted
    assert np.abs(core.tau - simulate(scenario('uncertain'), 1.5).tau).max() > 0.1


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_in_process_graph_with_the_policy_equals_the_env_rollout(tmp_path):
    """The lockstep graph with method 'policy' reproduces the env's rollout to 1e-9."""
    from nnref.nodes.graph.in_process import run_graph

    path = tmp_path / 'policy.json'
    save_policy(path, _policy())
    run = run_graph('compensated', 1.0, timeout=90.0, overrides={'compensator': {
        'method': 'policy', 'policy.path': str(path)}})
    env = env_rollout(load_policy(path), run.steps)
    assert run.steps == 200
    diff = compare({'force': run.result.force[:, 0], 'tau': run.result.tau,
                    'phi': run.result.phi, 'reference': run.result.reference,
                    'q': run.result.q}, env)
    assert max(diff.values()) <= 1e-9, diff
    assert np.abs(env.phi).max() > 1e-3


def test_policy_file_round_trip_and_layout(tmp_path):
    """A saved policy loads to the same function; its file names the observation."""
    policy = _policy((4,))
    path = tmp_path / 'p.json'
    save_policy(path, policy)
    loaded = load_policy(path)
    obs = np.linspace(-1.0, 1.0, len(observation_names(True)))
    assert np.array_equal(loaded.act(obs), policy.act(obs))
    assert loaded.sizes == [16, 4, 2]
    data = json.loads(path.read_text())
    assert data['observation'] == list(observation_names(True))
    assert np.all(np.abs(policy.act(100 * obs)) <= policy.action_scale)


@pytest.mark.parametrize('change, message', [
    (lambda d: d.update(format='nnref-weights-1'), "format 'nnref-weights-1'"),
    (lambda d: d.update(observation=d['observation'][:-1]), 'another observation'),
    (lambda d: d['layers'][0]['weights'][0].append(1.0), 'layers[0].weights[0]'),
    (lambda d: d['layers'][0].update(bias=[0.0, True]), 'is not a number'),
    (lambda d: d.update(action_scale=[0.05, -1.0]), 'must be positive'),
    (lambda d: d.update(extra=1), 'unknown keys extra'),
    (lambda d: d.update(layers=[]), 'non-empty list'),
])
def test_a_bad_policy_file_is_one_line(tmp_path, change, message):
    """The strict loader names the problem and the file in one line."""
    path = tmp_path / 'p.json'
    save_policy(path, _policy())
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    with pytest.raises(StateFileError) as caught:
        load_policy(path)
    text = str(caught.value)
    assert message in text and str(path) in text and '\n' not in text


def test_policy_law_refuses_a_missing_file_and_a_scale_beyond_the_envelope(tmp_path):
    """Method 'policy' needs a file, and the policy must fit the envelope."""
    with pytest.raises(ValueError, match='needs a policy file'):
        simulate(with_factors(scenario('compensated'), {'compensator.method': 'policy'}), 0.01)
    wide = Policy.zeros(action_scale=(0.2, 0.1))
    save_policy(tmp_path / 'wide.json', wide)
    with pytest.raises(ValueError, match='exceeds the envelope'):
        simulate(_policy_scenario(tmp_path / 'wide.json'), 0.01)


def test_the_node_refuses_a_missing_policy_file_in_one_line():
    """ros2 run nnref compensator -p method:=policy with no such file: one line, exit 2."""
    done = subprocess.run(['ros2', 'run', 'nnref', 'compensator', '--ros-args', '-p',
                           'method:=policy', '-p', 'policy.path:=/nonexistent/p.json'],
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    errors = [line for line in (done.stdout + done.stderr).splitlines() if 'error' in line]
    assert done.returncode == 2, done.stdout + done.stderr
    assert len(errors) == 1 and '/nonexistent/p.json' in errors[0], errors
    assert 'Traceback' not in done.stderr

