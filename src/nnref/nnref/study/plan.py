"""The runs of a study: every condition point x seed x (methods and reference runs).

A run's scenario is built in this order: the condition's base preset, its fixed factors, the
point's factors, the seed, then the method's overrides (or the reference's change). The two
reference runs of every point and seed, which the verdicts compare against:

- ``uncompensated``: the same condition without compensator (the sealed controller alone);
- ``nominal``: the impedance as designed: that, with the controller's model exact (rigid
  body with the plant's own data, both scales 1) and no joint friction (the paper's nominal
  case, Sec. V-B, in the condition's wall, task and sensor): the first-contact peak a method
  must not exceed. (With the condition's friction an exact model approaches more slowly than
  the designed impedance, so a compensator that cancels the friction would be judged against a
  peak the design never has.)

Identical runs (the same scenario and duration, the sensor's seed ignored when it has no
noise: e.g. the reference runs of every seed of a noise-free point) are simulated once
(``unique_simulations``).
"""

from dataclasses import dataclass, replace
import hashlib
from typing import Any, Optional

from nnref.core.controller import NominalModel
from nnref.core.friction import JointFriction
from nnref.core.scenarios import with_factors
from nnref.core.schema import replace_path

REFERENCES = ('uncompensated', 'nominal')


def reference_scenario(s, reference):
    """Return the reference run ``reference`` (see ``REFERENCES``) of scenario ``s``."""
    s = replace(s, compensator=None)
    if reference == 'nominal':
        s = replace(s, plant=replace(s.plant, friction=JointFriction()),
                    controller=replace(s.controller, model=NominalModel(rigid_body=s.plant.arm)))
    return s


@dataclass(frozen=True)
class Run:
    """One row of the study table.

    run_id: condition/pNNN/sSEED/method; order: its sort key (condition, point, seed, role
    in spec order); method: a method's name or a reference's; role: 'method' or 'reference';
    factors: ((factor, value), ...) of the condition's fixed and point factors; scenario:
    None when the method's overrides do not apply (error says why).
    """

    run_id: str
    order: tuple
    condition: str
    point: int
    seed: int
    method: str
    role: str
    duration: float
    factors: tuple
    scenario: Optional[Any]
    error: str = ''


def plan_runs(spec):
    """Return the runs of a StudySpec in table order."""
    runs = []
    roles = [(m.name, 'method', m.overrides) for m in spec.methods] + \
        [(r, 'reference', None) for r in REFERENCES]
    for ci, c in enumerate(spec.conditions):
        for pi, (point, point_scenario) in enumerate(zip(c.points, c.scenarios)):
            factors = c.fixed + point
            for si, seed in enumerate(c.seeds):
                seeded = with_factors(point_scenario, {'seed': seed})
                for ri, (name, role, overrides) in enumerate(roles):
                    s, error = seeded, ''
                    if role == 'reference':
                        s = reference_scenario(s, name)
                    else:
                        try:
                            s = with_factors(s, dict(overrides))
                        except ValueError as exc:
                            s, error = None, str(exc)
                    runs.append(Run(f'{c.name}/p{pi:03d}/s{seed}/{name}', (ci, pi, si, ri),
                                    c.name, pi, seed, name, role, c.duration, factors, s,
                                    error))
    return runs


def canonical(scenario):
    """Return the scenario with what cannot change its run normalized: a noise-free sensor's seed.

    The sensor draws no noise when its standard deviation is 0 (``Plant.measure``), so its seed
    is set to 0 there; the run is the same bit for bit.
    """
    if scenario.plant.sensor.force_noise_std == 0.0 and scenario.plant.sensor.seed != 0:
        return replace_path(scenario, 'plant.sensor.seed', 0)
    return scenario


def simulation_key(scenario, duration):
    """Return a content key of a simulation: equal for equal scenario and duration."""
    digest = hashlib.sha256(repr((scenario, duration)).encode()).hexdigest()
    return f'nnref-run-{digest[:32]}'


def unique_simulations(runs):
    """Return ({key: (scenario, duration)} in first-use order, [key or None per run])."""
    tasks, keys = {}, []
    for run in runs:
        if run.scenario is None:
            keys.append(None)
            continue
        scenario = canonical(run.scenario)
        key = simulation_key(scenario, run.duration)
        tasks.setdefault(key, (scenario, run.duration))
        keys.append(key)
    return tasks, keys
