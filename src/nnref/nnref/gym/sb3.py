"""The optional [rl] example: stable-baselines3 PPO (CPU torch) on nnref/SealedCell-v0.

Not part of the default install (``pip install -r requirements-rl.txt`` into .venv). PPO's
Gaussian policy acts through ``TanhActions``: u -> phi = action_scale * tanh(u), so its mean
network (tanh MLP, then linear) followed by the wrapper is a ``nnref.core.laws.policy.Policy``
(exactly, but for the clip of |u| at 10, where tanh differs from 1 by 4e-9), and ``export``
writes it as a policy file that runs as the compensator law 'policy' (the graph, the study),
without torch.

    python -m nnref.gym.sb3 --output DIR [--seed S] [--timesteps N] [--envs N]

writes DIR/policy.json (the deterministic policy: the mean) and DIR/ppo.zip (the model).
Rewards are normalized for the value function (``VecNormalize``, rewards only: the observation
is already normalized, and the exported policy must see what the law sees).
"""

import argparse
import os
import sys
import time

import gymnasium
import numpy as np

from nnref.core.laws.policy import Policy, save_policy
from nnref.gym.env import SealedCellEnv

ACTION_SCALE = (0.05, 0.1)
"""phi bounds of the example's policy (as the ARS baseline's)."""
U_BOUND = 10.0
"""stable-baselines3 needs a bounded Box: |u| <= 10, where tanh is 1 to 4e-9."""


class TanhActions(gymnasium.ActionWrapper):
    """Actions u become phi = action_scale * tanh(u) (the policy law's output layer)."""

    def __init__(self, env, action_scale=ACTION_SCALE):
        """Wrap ``env`` (a SealedCellEnv) with the action space |u| <= ``U_BOUND``."""
        super().__init__(env)
        self.action_scale = np.array(action_scale, dtype=np.float64)
        self.action_space = gymnasium.spaces.Box(-U_BOUND, U_BOUND, shape=(2,),
                                                 dtype=np.float64)

    def action(self, action):
        """Return phi of ``action``."""
        return self.action_scale * np.tanh(np.asarray(action, dtype=np.float64))


def make_env(**kwargs):
    """Return the example's environment: the sealed cell (uncertain) with ``TanhActions``."""
    return TanhActions(SealedCellEnv(**kwargs))


def export(model, action_scale=ACTION_SCALE, description=''):
    """Return the deterministic policy of a PPO model as a ``Policy`` (float64)."""
    import torch

    linear = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    activations = [m for m in model.policy.mlp_extractor.policy_net
                   if not isinstance(m, torch.nn.Linear)]
    if not all(isinstance(m, torch.nn.Tanh) for m in activations):
        raise ValueError('the policy network must use tanh activations')
    layers = [(m.weight.detach().double().numpy(), m.bias.detach().double().numpy())
              for m in [*linear, model.policy.action_net]]
    return Policy(layers, action_scale, last_action=True, description=description)


def train(seed=1, timesteps=300_000, envs=4, hidden=(16, 16)):
    """Train PPO on the uncertain cell; return the model."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_vec_env(make_env, n_envs=envs, seed=seed), norm_obs=False,
                        norm_reward=True)
    model = PPO('MlpPolicy', venv, seed=seed, device='cpu', n_steps=1000, batch_size=500,
                policy_kwargs={'net_arch': {'pi': list(hidden), 'vf': [64, 64]},
                               'log_std_init': -2.0})
    model.learn(total_timesteps=timesteps)
    return model


def main(argv=None):
    """Train, export, save (module docstring)."""
    parser = argparse.ArgumentParser(prog='python -m nnref.gym.sb3')
    parser.add_argument('--output', required=True)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--timesteps', type=int, default=300_000)
    parser.add_argument('--envs', type=int, default=4)
    ns = parser.parse_args(argv)
    os.makedirs(ns.output, exist_ok=True)
    start = time.monotonic()
    model = train(ns.seed, ns.timesteps, ns.envs)
    wall = time.monotonic() - start
    model.save(os.path.join(ns.output, 'ppo.zip'))
    path = os.path.join(ns.output, 'policy.json')
    save_policy(path, export(model, description=f'stable-baselines3 PPO, seed {ns.seed}, '
                                                f'{ns.timesteps} steps, {ns.envs} envs'))
    print(f'[ppo] trained {ns.timesteps} steps in {wall:.1f} s; policy {path}',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
