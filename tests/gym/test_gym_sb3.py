"""The [rl] example's wrapper and export (stable-baselines3 PPO; not trained here)."""

import numpy as np
import pytest

from nnref.core.laws.policy import load_policy, save_policy
from nnref.core.scenarios import scenario, with_factors
from nnref.core.simulation import simulate
from nnref.gym.sb3 import ACTION_SCALE, export, make_env


def test_the_wrapper_squashes_actions_into_the_policy_law_output():
    """Actions u become phi = action_scale * tanh(u): the deployed policy's output layer."""
    env = make_env(duration=0.05)
    env.reset(seed=1)
    u = np.array([3.0, -0.2])
    assert np.array_equal(env.action(u), np.array(ACTION_SCALE) * np.tanh(u))
    _, _, _, _, info = env.step(u)
    assert info['phi'] == (0.05 * np.tanh(3.0), 0.1 * np.tanh(-0.2))


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_the_ppo_example_constructs_and_exports_a_policy_file(tmp_path):
    """PPO on the wrapped env constructs; its mean network exports to a runnable policy."""
    pytest.importorskip('stable_baselines3', reason='the [rl] extra (requirements-rl.txt: '
                        'stable-baselines3 and torch) is not installed')
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(make_env, n_envs=2, seed=1, env_kwargs={'duration': 0.1})
    model = PPO('MlpPolicy', venv, seed=1, device='cpu', n_steps=20, batch_size=20,
                policy_kwargs={'net_arch': {'pi': [16, 16], 'vf': [64, 64]}})
    obs = venv.reset()
    mean, _ = model.predict(obs, deterministic=True)
    policy = export(model)
    assert policy.sizes == [16, 16, 16, 2]
    expected = np.array(ACTION_SCALE) * np.tanh(mean)
    assert np.allclose([policy.act(o) for o in obs], expected, atol=1e-6)
    path = tmp_path / 'ppo.json'
    save_policy(path, policy)
    core = simulate(with_factors(scenario('compensated'), {
        'compensator.method': 'policy', 'compensator.policy.path': str(path)}), 0.1)
    assert np.abs(core.phi).max() > 0.0
    assert load_policy(path).sizes == policy.sizes
