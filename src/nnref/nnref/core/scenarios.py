"""Scenario presets of the paper's simulation study (Sec. V).

- nominal: the controller's model is exact and the joints have no friction (Sec. V-B).
- uncertain: the controller's model is a constant diagonal guess ('robot dynamics model
  assumed unknown') and the joints have viscous and Coulomb friction (Sec. V-C, Figs. 7, 9).
- compensated: exactly 'uncertain' plus the neural reference compensator (Figs. 7-11).
"""

from dataclasses import dataclass, field
from typing import Optional

from nnref.core.compensator import CompensatorConfig
from nnref.core.controller import ControllerConfig, NominalModel
from nnref.core.friction import JointFriction
from nnref.core.plant import PlantConfig
from nnref.core.trajectory import TaskConfig

UNCERTAIN_FRICTION = JointFriction(viscous=(4.0, 2.0), coulomb=(2.0, 1.0), velocity_scale=0.01)
UNKNOWN_MODEL = NominalModel(kind='diagonal', inertia=(1.0, 0.3))


@dataclass(frozen=True)
class Scenario:
    """One simulation case: the world, the sealed controller, the task, the compensator."""

    name: str
    plant: PlantConfig = field(default_factory=PlantConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    compensator: Optional[CompensatorConfig] = None


def scenario(name):
    """Return the preset ``Scenario`` called ``name`` (nominal, uncertain, compensated)."""
    if name == 'nominal':
        return Scenario('nominal')
    if name in ('uncertain', 'compensated'):
        return Scenario(
            name,
            plant=PlantConfig(friction=UNCERTAIN_FRICTION),
            controller=ControllerConfig(model=UNKNOWN_MODEL),
            compensator=CompensatorConfig() if name == 'compensated' else None)
    raise ValueError(f'unknown scenario {name!r}; choose one of {SCENARIO_NAMES}')


SCENARIO_NAMES = ('nominal', 'uncertain', 'compensated')
