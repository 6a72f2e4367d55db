"""nnref as a Gymnasium environment: ``gymnasium.make('nnref/SealedCell-v0')`` after import.

Importing this package registers ``ENV_ID`` (``nnref.gym.env.SealedCellEnv``: spaces, reward,
reset options); ``gymnasium.make('nnref.gym:nnref/SealedCell-v0')`` imports it on the way.
"""

from gymnasium.envs.registration import register, registry

from nnref.gym.env import RewardConfig, SealedCellEnv

ENV_ID = 'nnref/SealedCell-v0'

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point='nnref.gym.env:SealedCellEnv')

__all__ = ['ENV_ID', 'RewardConfig', 'SealedCellEnv']
