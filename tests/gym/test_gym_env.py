"""The Gymnasium environment of the sealed cell: API, determinism, the compensator's path."""

import os
import subprocess
import sys
import warnings

import gymnasium
from gymnasium.utils.env_checker import check_env
import numpy as np
import pytest

from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate
from nnref.gym import ENV_ID, SealedCellEnv
from nnref.gym.env import draw_factors, suite_distributions
from nnref.study.spec import parse_spec

FIELDS = ('q', 'qd', 'force', 'tool', 'desired', 'reference', 'desired_force', 'tau', 'phi',
          'contact', 'true_force')


def _episode(env, seed, options=None, steps=None, action_seed=0):
    """Return (observations, rewards, infos) of an episode of seeded random actions."""
    obs, info = env.reset(seed=seed, options=options)
    env.action_space.seed(action_seed)
    observations, rewards = [obs], []
    for _ in range(steps or 10 ** 9):
        obs, reward, terminated, truncated, _ = env.step(0.05 * env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), info


def test_check_env_passes():
    """Gymnasium's env_checker accepts the environment, its render mode included."""
    env = gymnasium.make(ENV_ID, render_mode='rgb_array', duration=0.5).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        check_env(env)
    # The only remark is the action Box not being [-1, 1]: it is the envelope, on purpose.
    remarks = [str(w.message) for w in caught if 'symmetric and normalized' not in
               str(w.message)]
    assert remarks == []


def test_registered_and_made_by_id():
    """gymnasium.make(ENV_ID) after importing nnref.gym, with the documented spaces."""
    env = gymnasium.make(ENV_ID, duration=0.1)
    assert isinstance(env.unwrapped, SealedCellEnv)
    assert env.action_space.low.tolist() == [-0.1, -0.5]  # the envelope's max_correction
    assert env.action_space.dtype == env.observation_space.dtype == np.float64
    assert env.observation_space.shape == (16,)
    env.close()


def test_made_by_module_id_in_a_fresh_process():
    """'nnref.gym:nnref/SealedCell-v0' imports the package on the way (gymnasium 1.x)."""
    code = ('import gymnasium; env = gymnasium.make("nnref.gym:nnref/SealedCell-v0"); '
            'print(env.reset(seed=1)[0].shape)')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == '(16,)'


def test_zero_action_is_the_uncertain_cell_exactly():
    """Commanding phi = 0 every step is the uncompensated cell of the core, bit for bit."""
    env = SealedCellEnv(duration=1.0)
    env.reset(seed=3)
    while not env.step(np.zeros(2))[3]:
        pass
    core = simulate(scenario('uncertain'), 1.0)
    result = env.result()
    for name in FIELDS:
        assert np.array_equal(getattr(result, name), getattr(core, name)), name
    assert result.force[:, 0].max() > 15.0  # it touched the wall


def test_same_seed_same_episode_bit_for_bit():
    """Domain-randomized episodes: the same seed gives the same episode, another does not."""
    options = {'randomize': 'suite', 'duration': 0.5}
    a = _episode(SealedCellEnv(), 11, options)
    b = _episode(SealedCellEnv(), 11, options)
    c = _episode(SealedCellEnv(), 12, options)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert a[2] == b[2]
    assert a[2]['factors'] != c[2]['factors']
    assert not np.array_equal(a[1], c[1])


def test_randomization_is_the_study_drawing():
    """The suite's factors, drawn by the study spec's sample design with the episode's seed."""
    distributions = suite_distributions()
    assert 'wall_stiffness' in distributions and 'latency' in distributions
    env = SealedCellEnv()
    _, info = env.reset(seed=5, options={'randomize': distributions})
    drawn = dict(info['factors'])
    drawn.pop('seed')
    # The spec's own drawing with some seed gives the same point: which seed, the env drew.
    spec = parse_spec({'methods': {'m': {}}, 'conditions': [{'name': 'c', 'sample': {
        'n': 1, 'seed': int(np.random.default_rng(5).integers(0, 2 ** 31 - 1, 2)[1]),
        'factors': distributions}}]})
    assert drawn == dict(spec.conditions[0].points[0])
    assert env.scenario.plant.wall.stiffness == drawn['wall_stiffness']
    assert env.scenario.latency == drawn['latency']
    with pytest.raises(ValueError, match='log_uniform'):
        draw_factors({'wall_stiffness': {'log_uniform': [-1.0, 2.0]}}, 1)


def test_reset_options_choose_preset_and_factors():
    """Options: preset, factors (the seed factor too), duration; unknown ones are refused."""
    env = SealedCellEnv()
    _, info = env.reset(seed=1, options={'preset': 'unknown_model', 'duration': 0.05,
                                         'factors': {'wall_stiffness': 2000.0, 'seed': 4}})
    assert env.scenario.plant.wall.stiffness == 2000.0
    assert env.scenario.plant.sensor.seed == 4 and info['factors']['seed'] == 4
    assert env.scenario.task.start[1] == 0.1  # the harsh preset's y centre
    assert env.scenario.compensator.method == 'action'
    steps = 0
    while not env.step(np.zeros(2))[3]:
        steps += 1
    assert steps + 1 == 10
    env.reset(seed=1)
    assert env.scenario.plant.wall.stiffness == 10000.0  # options hold for one episode
    with pytest.raises(ValueError, match='unknown reset options'):
        env.reset(options={'presett': 'nominal'})
    with pytest.raises(ValueError, match='envelope bounds'):
        env.reset(options={'factors': {'compensator.envelope.max_correction': [0.2, 0.5]}})


def test_the_action_goes_through_the_envelope_and_the_guard():
    """A correction beyond the envelope is clamped; one that keeps hitting it trips the guard."""
    env = SealedCellEnv(duration=1.0)
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.array([1.0, 0.0]))
    assert info['phi'] == (0.1, 0.0)  # the bound of |phi_p|
    _, _, _, _, info = env.step(np.array([-1.0, 0.0]))
    assert info['phi'] == (0.1 - 0.025, 0.0)  # and of its change in one step
    total, trips = 0.0, 0
    for _ in range(30):
        _, reward, _, _, info = env.step(np.array([1.0, -1.0]))
        total += reward
        trips = info['divergence_trips']
    assert trips == 1  # 'correction saturated at the envelope'
    assert env.loop.compensator.guard.tripped
    assert info['phi'] == (0.0, 0.0)  # the 'relearn' fallback passes the raw trajectory
    assert total < -env.reward_config.divergence


def test_protective_stop_terminates_with_its_penalty():
    """A protective stop latches: terminated, and it costs every step that was left."""
    env = SealedCellEnv(duration=1.0, factors={'controller.safety.stop.force_limit': 25.0})
    env.reset(seed=1)
    for k in range(1, 201):
        _, reward, terminated, truncated, info = env.step(np.zeros(2))
        if terminated:
            break
    assert terminated and not truncated and info['stopped']
    assert reward < -env.reward_config.stop * (200 - k)


def test_render_rgb_array():
    """rgb_array: an image of the arm at the wall and the force trace."""
    env = SealedCellEnv(render_mode='rgb_array', duration=0.5)
    env.reset(seed=1)
    for _ in range(40):
        env.step(np.zeros(2))
    image = env.render()
    assert image.dtype == np.uint8 and image.shape == (288, 640, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 20
    assert SealedCellEnv().render() is None


def test_vector_env_of_8_sync():
    """gymnasium.make_vec with 8 environments (sync): seeded, stepped, autoreset."""
    envs = gymnasium.make_vec(ENV_ID, num_envs=8, vectorization_mode='sync', duration=0.05)
    obs, _ = envs.reset(seed=list(range(8)))
    assert obs.shape == (8, 16)
    for _ in range(12):
        obs, rewards, terminated, truncated, _ = envs.step(np.zeros((8, 2)))
    assert rewards.shape == (8,) and np.all(np.isfinite(rewards))
    envs.close()


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_vector_env_of_8_async_equals_sync():
    """8 environments in subprocesses give what the sync vector env gives."""
    runs = []
    for mode in ('async', 'sync'):
        envs = gymnasium.make_vec(ENV_ID, num_envs=8, vectorization_mode=mode,
                                  duration=0.25, randomize='suite')
        obs, _ = envs.reset(seed=list(range(8)))
        rewards = []
        for _ in range(40):
            obs, reward, _, _, _ = envs.step(np.full((8, 2), 0.001))
            rewards.append(reward)
        envs.close()
        runs.append((obs, np.array(rewards)))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_readme_documents_the_observation():
    """The README's observation table is OBSERVATION (names, order, scales)."""
    import pathlib
    import re

    from nnref.core.laws.policy import LAST_ACTION, OBSERVATION

    readme = (pathlib.Path(__file__).resolve().parents[2] / 'README.md').read_text()
    rows = re.findall(r'^\| (\d+) \| `(\w+)` \| (.*?) \| ([\d.]+) \|$', readme, flags=re.M)
    expected = [(str(i), name, what, f'{scale:g}') for i, (name, scale, what) in
                enumerate(OBSERVATION)]
    expected += [(str(len(OBSERVATION) + i), name, what, '1') for i, (name, what) in
                 enumerate(LAST_ACTION)]
    assert rows == expected
