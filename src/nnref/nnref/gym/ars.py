"""The baseline learner: augmented random search (ARS V1-t) on a linear or small MLP policy.

Mania, Guy and Recht, "Simple random search of static linear policies is competitive for
reinforcement learning" (NeurIPS 2018), algorithm V1-t, on the flat parameters theta of a
``nnref.core.laws.policy.Policy`` (the observation is already normalized, so V1, not V2):

    for each of N directions delta_i ~ N(0, I): r_i+- = return(theta +- noise * delta_i)
    keep the ``top`` directions by max(r_i+, r_i-); sigma_R = std of their 2 top returns
    theta <- theta + step_size / (top * sigma_R) * sum (r_i+ - r_i-) delta_i

A return is the sum of the environment's rewards (``nnref.gym.env``) over ``episodes`` episodes
(by default one episode of the uncertain cell: noise-free, so one episode is exact). The
candidates of an iteration share reset seeds drawn for that iteration (with domain
randomization, a new draw of cells each iteration); theta itself is evaluated on the fixed
seeds 1 .. episodes, so its returns compare across iterations. Numpy
only; the episodes of an iteration run in parallel on Dask (``nnref.study.runner``) or
serially. The policy kept is the best evaluated theta (each iteration evaluates its theta
once more, the last one also the theta of its update), and the same seed gives the same policy
wherever the episodes ran.
"""

from dataclasses import dataclass
import time

import numpy as np

from nnref.core.laws.policy import Policy
from nnref.core.schema import check, param
from nnref.gym.env import SealedCellEnv

ENV_DEFAULTS = {'preset': 'uncertain'}
"""The training environment: the uncertain cell (the paper's Sec. V-C)."""


@dataclass(frozen=True)
class ArsConfig:
    """Hyper-parameters of ARS V1-t (module docstring) and the policy's shape."""

    iterations: int = param(150, 'ARS iterations', low=1, high=100000)
    directions: int = param(8, 'random directions per iteration', low=1, high=10000)
    top: int = param(4, 'best directions used per update', low=1, high=10000)
    step_size: float = param(0.02, 'step size alpha', low=0.0, open_low=True, high=100.0)
    noise: float = param(0.03, 'exploration noise nu on theta', low=0.0, open_low=True,
                         high=100.0)
    hidden: tuple = param((), 'hidden layer widths (empty: a linear policy)', low=1,
                          high=256, length=None)
    action_scale: tuple = param((0.05, 0.1), 'output bounds of the policy (phi_p [m], phi_f '
                                '[m/s]); within the envelope', low=0.0, open_low=True,
                                high=1e9)
    episodes: int = param(1, 'episodes of one return', low=1, high=10000)
    seed: int = param(1, 'seed of the random directions', low=0, high=2 ** 31 - 1)

    def __post_init__(self):
        """Validate the hyper-parameters."""
        check(self)
        if self.top > self.directions:
            raise ValueError(f'top = {self.top} exceeds directions = {self.directions}')


def rollout(env, policy, seed=None, options=None):
    """Run one episode of ``policy`` in ``env``; return (return, last info)."""
    observation, _ = env.reset(seed=seed, options=options)
    total = 0.0
    while True:
        observation, reward, terminated, truncated, info = env.step(policy.act(observation))
        total += reward
        if terminated or truncated:
            return total, info


_ENVS = {}


def evaluate(job):
    """Return (training return, CPU seconds) of one candidate: job = (policy, kwargs, seeds).

    The function a worker runs (one environment per process and kwargs, reused).
    """
    start = time.process_time()
    policy, kwargs, seeds = job
    key = repr(sorted(kwargs.items()))
    env = _ENVS.get(key)
    if env is None:
        env = _ENVS[key] = SealedCellEnv(**kwargs)
    total = sum(rollout(env, policy, int(seed))[0] for seed in seeds)
    return total, time.process_time() - start


@dataclass
class Training:
    """What a training produced: the policy kept and the learning curve.

    curve: per iteration (iteration, return of its theta, best so far, elapsed s);
    zero_return: the return of the zero policy (no compensation); wall_time, cpu_time: of the
    training, and of its episodes (s; CPU seconds do not depend on what else the machine ran).
    """

    policy: Policy
    curve: list
    zero_return: float
    wall_time: float
    cpu_time: float
    episodes: int


def train(config, executor, env_kwargs=None, progress=None):
    """Run ARS (module docstring) with ``executor`` (``nnref.study.runner``); return Training.

    progress(iteration, iterations, return, best, zero return, elapsed) is called after every
    iteration.
    """
    kwargs = {**ENV_DEFAULTS, **(env_kwargs or {})}
    evaluation = tuple(range(1, config.episodes + 1))
    draws = np.random.default_rng([config.seed, 1])  # apart from the directions' generator
    rng = np.random.default_rng(config.seed)
    template = Policy.zeros([int(n) for n in config.hidden], config.action_scale,
                            description=f'ARS V1-t on {kwargs}, {config}')
    theta = template.parameters()
    start = time.monotonic()
    tag = f'ars-{config.seed}-{time.time_ns()}'
    cpu, episodes = [0.0], [0]

    def run(jobs):
        results = executor.map(evaluate, jobs)
        cpu[0] += sum(seconds for _, seconds in results.values())
        episodes[0] += len(jobs) * config.episodes
        return {key: value for key, (value, _) in results.items()}

    zero_return = best_return = run({f'{tag}-zero': (template, kwargs, evaluation)})[
        f'{tag}-zero']
    best, curve = theta, []
    for iteration in range(1, config.iterations + 1):
        deltas = rng.standard_normal((config.directions, theta.size))
        seeds = tuple(int(s) for s in draws.integers(0, 2 ** 31 - 1, config.episodes))
        jobs = {f'{tag}-{iteration}-theta': (template.with_parameters(theta), kwargs,
                                             evaluation)}
        for i, delta in enumerate(deltas):
            for sign in (1, -1):
                candidate = template.with_parameters(theta + sign * config.noise * delta)
                jobs[f'{tag}-{iteration}-{i}{"+-"[sign < 0]}'] = (candidate, kwargs, seeds)
        returns = run(jobs)
        current = returns[f'{tag}-{iteration}-theta']
        if current > best_return:
            best, best_return = theta, current
        plus = np.array([returns[f'{tag}-{iteration}-{i}+'] for i in range(config.directions)])
        minus = np.array([returns[f'{tag}-{iteration}-{i}-'] for i in range(config.directions)])
        order = np.argsort(-np.maximum(plus, minus), kind='stable')[:config.top]
        sigma = float(np.std(np.concatenate([plus[order], minus[order]])))
        if sigma > 0.0:
            step = (plus[order] - minus[order]) @ deltas[order]
            theta = theta + config.step_size / (config.top * sigma) * step
        if iteration == config.iterations:  # the last update is evaluated too
            key = f'{tag}-final'
            final = run({key: (template.with_parameters(theta), kwargs, evaluation)})[key]
            if final > best_return:
                best, best_return = theta, final
        elapsed = time.monotonic() - start
        curve.append((iteration, current, best_return, elapsed))
        if progress is not None:
            progress(iteration, config.iterations, current, best_return, zero_return, elapsed)
    return Training(template.with_parameters(best), curve, zero_return,
                    time.monotonic() - start, cpu[0], episodes[0])
