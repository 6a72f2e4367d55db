"""The sealed cell as a Gymnasium environment (``nnref/SealedCell-v0``).

One step of the environment is one control step of the core closed loop
(``nnref.core.simulation.ClosedLoop``, the lockstep twin of the ROS graph): the agent may act
*only* through the sealed controller's reference, as the compensator node does.

- **Action**: the reference correction (phi_p [m], phi_f [m/s]) in the compensator's units, a
  ``Box`` with the envelope's bounds (``EnvelopeConfig.max_correction``, default +-0.1 m,
  +-0.5 m/s). It is the output of the compensator law 'action'
  (``nnref.core.laws.policy.ActionLaw``), so it goes the compensator's own way: the envelope
  (magnitude and rate clamps), the divergence guard and its fallback, the reference rewrite
  (phi_p shifts the desired y, phi_f the velocity of the x reference). A policy deployed as
  method 'policy' acts through exactly this path in the graph.
- **Observation**: ``nnref.core.laws.policy.observe`` of the compensator's sample of the step
  (the measured tool x, y, vx, vy, the measured force, the raw reference, F_d, the contact
  decision; with ``last_action`` the last action over the bounds), scaled as
  ``OBSERVATION`` documents, clipped to +-10: a float64 ``Box``. The policy law computes the
  same function of the same sample.
- **Reward** (``RewardConfig``): minus (force error / force_scale)^2 + (y error / y_scale)^2
  of the noise-free contact force and the true tool y after the step (the force error from the
  first contact on), minus ``contact_loss`` per loss of contact after the first,
  ``divergence`` per trip of the divergence guard, and ``stop`` for every step the episode had
  left when the controller's protective stop latched (which terminates the episode: a stop
  must never pay). Truncated after ``duration`` seconds.
- **Reset** ``reset(seed=..., options=...)``: the same seed gives the same episode, bit for bit.
  Options (each defaults to the constructor's argument of the same name): ``preset`` (a
  scenario of ``nnref.core.scenarios``), ``factors`` ({factor or dotted path: value}, applied
  by ``with_factors``; ``seed`` is the scenario's seed factor, by default drawn from the reset
  seed), ``randomize`` (domain randomization: a study spec's ``sample`` factors
  {factor: {uniform: [lo, hi]}, ...} or 'suite', the standard suite's random condition; drawn
  by ``nnref.study.spec`` from the reset seed), ``duration`` [s].
- **Render** ``render_mode='rgb_array'``: the arm, the wall and the force trace (matplotlib
  Agg, headless).
"""

from dataclasses import dataclass, replace
import math

import gymnasium
import numpy as np

from nnref.core.compensator import CompensatorConfig
from nnref.core.laws.policy import OBSERVATION_LIMIT, observation_names, observe
from nnref.core.plant import Plant
from nnref.core.scenarios import scenario, with_factors
from nnref.core.schema import check, param
from nnref.core.signals import reference_tuple
from nnref.core.simulation import ClosedLoop, SERIES, SimulationResult
from nnref.study.spec import parse_spec, SpecError

OPTIONS = ('preset', 'factors', 'randomize', 'duration')
SUITE = 'suite'
SUITE_SPEC = 'robustness.yaml'
SUITE_CONDITION = 'random'
SEED_RANGE = 2 ** 31 - 1


@dataclass(frozen=True)
class RewardConfig:
    """The reward of a step (module docstring): scales of the errors and the penalties."""

    force_scale: float = param(1.0, 'force error of cost 1', unit='N', low=0.0, open_low=True,
                               high=1e9)
    y_scale: float = param(0.001, 'y error of cost 1', unit='m', low=0.0, open_low=True,
                           high=1e9)
    contact_loss: float = param(1000.0, 'penalty of a contact loss after the first contact',
                                low=0.0, high=1e12)
    divergence: float = param(10000.0, 'penalty of a trip of the divergence guard', low=0.0,
                              high=1e12)
    stop: float = param(10000.0, 'penalty per step left when the protective stop latches',
                        low=0.0, high=1e12)

    def __post_init__(self):
        """Validate the scales and penalties."""
        check(self)


def with_action_law(s):
    """Return scenario ``s`` with the compensator law 'action' in front of its controller."""
    comp = s.compensator if s.compensator is not None else CompensatorConfig()
    return replace(s, name=f'{s.name}+action',
                   compensator=replace(comp, method='action', mode='learn'))


def suite_distributions():
    """Return the ``sample`` factors of the standard suite's random condition."""
    import yaml

    from nnref.lockstep.spec import config_dir

    path = f'{config_dir()}/studies/{SUITE_SPEC}'
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    for condition in data['conditions']:
        if condition['name'] == SUITE_CONDITION:
            return condition['sample']['factors']
    raise ValueError(f'{path} has no condition {SUITE_CONDITION!r}')


def draw_factors(distributions, seed):
    """Return one point {factor: value} drawn from a spec's ``sample`` factors with ``seed``.

    The drawing is the study's (``nnref.study.spec``, design ``sample``, n = 1); a bad
    distribution is a ValueError naming it.
    """
    try:
        spec = parse_spec({'methods': {'env': {}}, 'conditions': [
            {'name': 'episode', 'sample': {'n': 1, 'seed': seed, 'factors': distributions}}]})
    except SpecError as exc:
        raise ValueError(f"randomize: {str(exc).replace('conditions[0].sample.', '')}") \
            from None
    return dict(spec.conditions[0].points[0])


def episode_scenario(preset, factors=None, randomize=None, seed=0, sample_seed=0):
    """Return (scenario, factors applied) of an episode (see the module docstring)."""
    factors = dict(factors or {})
    drawn = {}
    if randomize is not None:
        drawn = draw_factors(suite_distributions() if randomize == SUITE else randomize,
                             sample_seed)
    applied = {**drawn, **factors}
    applied.setdefault('seed', seed)
    return with_factors(with_action_law(scenario(preset)), applied), applied


class _HeldPlant(Plant):
    """The plant whose sensor reading of a step is taken once, however often it is asked.

    The environment observes the reading of step k before the loop uses it in step k: one
    noise draw per step, as in ``simulate``.
    """

    def reset(self):
        """Return to the initial state; no reading held."""
        super().reset()
        self._held = None

    def measure(self):
        """Return the reading of this step (taken at the first call of the step)."""
        if self._held is None or self._held[0] != self.step_index:
            self._held = (self.step_index, super().measure())
        return self._held[1]


class SealedCellEnv(gymnasium.Env):
    """The sealed cell: act on the reference only (module docstring)."""

    metadata = {'render_modes': ['rgb_array'], 'render_fps': 20}

    def __init__(self, preset='uncertain', factors=None, randomize=None, duration=5.0,
                 last_action=True, reward=None, render_mode=None, compiled=True):
        """Set the defaults of the reset options, the spaces and the reward.

        The action bounds are the envelope's of ``preset`` with ``factors``; every episode
        must keep them.
        """
        if render_mode is not None and render_mode not in self.metadata['render_modes']:
            raise ValueError(f'render_mode {render_mode!r}: only rgb_array')
        self.defaults = {'preset': preset, 'factors': dict(factors or {}),
                         'randomize': randomize, 'duration': float(duration)}
        self.reward_config = reward if reward is not None else RewardConfig()
        self.last_action = bool(last_action)
        self.render_mode = render_mode
        self.compiled = compiled
        s, _ = episode_scenario(preset, factors)
        self.bounds = s.compensator.envelope.max_correction
        high = np.array(self.bounds, dtype=np.float64)
        self.action_space = gymnasium.spaces.Box(-high, high, dtype=np.float64)
        n = len(observation_names(self.last_action))
        self.observation_space = gymnasium.spaces.Box(-OBSERVATION_LIMIT, OBSERVATION_LIMIT,
                                                      shape=(n,), dtype=np.float64)
        self.loop = self.law = self.scenario = None
        self._figure = None

    def reset(self, *, seed=None, options=None):
        """Start an episode (module docstring); return (observation, info)."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {', '.join(unknown)} "
                             f"(known: {', '.join(OPTIONS)})")
        o = {**self.defaults, **options}
        seed, sample_seed = (int(v) for v in self.np_random.integers(0, SEED_RANGE, 2))
        self.scenario, applied = episode_scenario(o['preset'], o['factors'], o['randomize'],
                                                  seed, sample_seed)
        if self.scenario.compensator.envelope.max_correction != self.bounds:
            raise ValueError('the envelope bounds are the action space: set them when the '
                             'environment is made, not per episode')
        self.loop = ClosedLoop(self.scenario)
        self.loop.plant = _HeldPlant(self.scenario.plant, compiled=self.compiled)
        self.law = self.loop.compensator.law
        self.steps = max(1, int(round(float(o['duration']) / self.scenario.plant.period)))
        self.k = 0
        self.rows = []
        self.touched = self.in_contact = False
        self.trips = self.contact_losses = 0
        return self._observe(), {'factors': applied}

    def _observe(self):
        """Take the compensator's sample of the current step; return its observation."""
        loop = self.loop
        m = loop.plant.measure()
        self.sample = loop.compensator.sample(m, loop.task.sample(m.t),
                                              loop.task.desired_force(m.t))
        self.true_force = loop.plant.true_contact_force()
        return observe(self.sample, self.law.last_action if self.last_action else None,
                       self.bounds)

    def step(self, action):
        """Run one control step with the correction ``action``; return the Gymnasium 5-tuple."""
        if self.loop is None:
            raise RuntimeError('call reset() before step()')
        loop, rc, before = self.loop, self.reward_config, self.sample
        self.law.command(np.asarray(action, dtype=np.float64).reshape(2))
        true_force = self.true_force
        m, desired, _, f_d, tau = loop.step()
        comp = loop.compensator
        self.rows.append((m.t, *m.q, *m.qd, *m.force, before.x, before.y,
                          *reference_tuple(desired), *reference_tuple(loop.published), f_d,
                          *tau, *comp.phi, float(loop.controller.in_contact), *true_force))
        self.k += 1
        observation = self._observe()
        # The consequence of the action: the true state of the next step (joints are exact).
        now, fx = self.sample, self.true_force[0]
        touching = fx > self.scenario.controller.contact_threshold
        lost = self.in_contact and not touching
        self.touched, self.in_contact = self.touched or touching, touching
        force_error = now.f_d - fx if self.touched else 0.0
        y_error = now.raw.y - now.y
        cost = (force_error / rc.force_scale) ** 2 + (y_error / rc.y_scale) ** 2
        trips = comp.guard.trip_count - self.trips
        self.trips += trips
        self.contact_losses += lost
        stopped = loop.supervisor.stop.latched
        cost += rc.contact_loss * lost + rc.divergence * trips
        if stopped:
            cost += rc.stop * (self.steps - self.k + 1)
        reward = -cost if math.isfinite(cost) else -rc.stop * (self.steps + 1)
        info = {'t': now.t, 'force_error': force_error, 'y_error': y_error, 'phi': comp.phi,
                'contact_losses': self.contact_losses, 'divergence_trips': self.trips,
                'stopped': stopped}
        return observation, float(reward), bool(stopped), self.k >= self.steps and not \
            stopped, info

    def result(self):
        """Return the episode so far as a ``SimulationResult`` (what ``simulate`` records)."""
        return SimulationResult.from_rows(self.rows, SERIES)

    def render(self):
        """Return an RGB image (H, W, 3) of the arm, the wall and the force trace."""
        if self.render_mode != 'rgb_array' or self.loop is None:
            return None
        from nnref.gym.render import draw

        if self._figure is None:
            from matplotlib.figure import Figure

            self._figure = Figure(figsize=(8, 3.6), dpi=80)
        return draw(self._figure, self.loop, self.rows, self.steps)

    def close(self):
        """Drop the figure."""
        self._figure = None
