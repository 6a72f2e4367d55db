"""Scenario presets of the paper's simulation study (Sec. V) and the factors of the suite.

Presets:

- nominal: the controller's model is exact and the joints have no friction (Sec. V-B).
- uncertain: the controller's model is a constant diagonal guess and the joints have viscous
  and Coulomb friction (Sec. V-C, Figs. 7, 9). It is a mild case: the guess is within about
  +-14 % of the true diagonal at the working point, and with the task centred on y = 0 the
  x row of the Jacobian has J11 = -y = 0, so joint-1 friction does not reach the force axis.
- unknown_model: the paper's 'robot dynamics model assumed to be unknown' taken literally:
  D-hat = 0.5 D(q), h-hat = 0, viscous 5 N m s/rad and Coulomb 2 N m friction on both joints,
  the task centred at y = 0.1 m (J11 = -0.1 m: joint-1 friction pushes on the wall).
- compensated, unknown_model_compensated: the same cells plus the reference compensator.

A scenario is a tree of configuration dataclasses (``nnref.core.schema``): any of its
parameters can be changed by dotted path (``with_factors(preset, {'plant.wall.stiffness':
1000.0})``), and ``FACTORS`` names the suite's factors, a few of which set several paths at
once (a y centre moves the robot's start and the task together).
"""

from dataclasses import dataclass, replace
import math
from typing import Optional

from nnref.core.compensator import CompensatorConfig
from nnref.core.controller import ControllerConfig, NominalModel
from nnref.core.friction import JointFriction
from nnref.core.plant import PlantConfig
from nnref.core.schema import replace_path
from nnref.core.trajectory import TaskConfig

UNCERTAIN_FRICTION = JointFriction(viscous=(4.0, 2.0), coulomb=(2.0, 1.0), velocity_scale=0.01)
DIAGONAL_GUESS = NominalModel(kind='diagonal', inertia=(1.0, 0.3))
HARSH_FRICTION = JointFriction(viscous=(5.0, 5.0), coulomb=(2.0, 2.0), velocity_scale=0.01)
HALF_MODEL = NominalModel(kind='rigid_body', inertia_scale=0.5, bias_scale=0.0)
HARSH_CENTRE = 0.1


@dataclass(frozen=True)
class Scenario:
    """One simulation case: the world, the sealed controller, the task, the compensator.

    latency: reference latency in control steps (0 = lockstep; see ``nnref.core.simulation``).
    """

    name: str
    plant: PlantConfig = PlantConfig()
    controller: ControllerConfig = ControllerConfig()
    task: TaskConfig = TaskConfig()
    compensator: Optional[CompensatorConfig] = None
    latency: int = 0

    def __post_init__(self):
        """Validate the parts that only make sense together."""
        if not (isinstance(self.latency, int) and 0 <= self.latency <= 20):
            raise ValueError(f'Scenario.latency must be an integer number of steps in [0, 20]: '
                             f'{self.latency!r}')
        if (self.compensator is not None
                and self.compensator.period != self.plant.period):
            raise ValueError(f'the compensator period {self.compensator.period} s differs from '
                             f'the plant period {self.plant.period} s')


def _cell(name, friction, model, centre=0.0):
    start = (PlantConfig().initial_position[0], centre)
    return Scenario(name, plant=PlantConfig(friction=friction, initial_position=start),
                    controller=ControllerConfig(model=model), task=TaskConfig(start=start))


PRESETS = {
    'nominal': Scenario('nominal'),
    'uncertain': _cell('uncertain', UNCERTAIN_FRICTION, DIAGONAL_GUESS),
    'unknown_model': _cell('unknown_model', HARSH_FRICTION, HALF_MODEL, HARSH_CENTRE),
}
PRESETS['compensated'] = replace(PRESETS['uncertain'], name='compensated',
                                 compensator=CompensatorConfig())
PRESETS['unknown_model_compensated'] = replace(PRESETS['unknown_model'],
                                               name='unknown_model_compensated',
                                               compensator=CompensatorConfig())
SCENARIO_NAMES = tuple(PRESETS)
CELLS = {'compensated': 'uncertain', 'unknown_model_compensated': 'unknown_model'}
"""The uncompensated twin of each compensated preset (the same plant, controller and task)."""


def scenario(name):
    """Return the preset ``Scenario`` called ``name`` (see ``SCENARIO_NAMES``)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f'unknown scenario {name!r}; choose one of '
                         f"{', '.join(SCENARIO_NAMES)}") from None


def _y_centre(s, value):
    x0 = s.task.start[0]
    s = replace_path(s, 'plant.initial_position', (s.plant.initial_position[0], value))
    return replace_path(s, 'task.start', (x0, value))


def _both_joints(path):
    def apply(s, value):
        return replace_path(s, path, (value, value))
    return apply


def _approach_speed(s, value):
    # The quintic smooth step peaks at 15/8 of the mean speed.
    distance = abs(s.task.environment_estimate - s.task.start[0])
    return replace_path(s, 'task.approach_duration', 1.875 * distance / value)


def _wall_slope(s, value):
    s = replace_path(s, 'plant.wall.slope', 0.0)
    s = replace_path(s, 'plant.wall.profile', 'sloped' if value else 'flat')
    return replace_path(s, 'plant.wall.slope', value)


def _wall_offset(s, value):
    return replace_path(s, 'plant.wall.position', PlantConfig().wall.position + value)


def _payload(s, value):
    # A payload carried by link 2 (spread over it: a heavier second link); the controller's
    # model does not know it.
    m1, m2 = PlantConfig().arm.link_masses
    return replace_path(s, 'plant.arm.link_masses', (m1, m2 + value))


def _tilt(s, value):
    # The arm's plane tilted by ``value`` degrees about x: gravity 9.81 sin(tilt) along -y.
    return replace_path(s, 'plant.arm.gravity', 9.81 * math.sin(math.radians(value)))


def _path(path):
    def apply(s, value):
        return replace_path(s, path, value)
    return apply


def _seed(s, value):
    s = replace_path(s, 'plant.sensor.seed', value)
    if s.compensator is not None:
        s = replace_path(s, 'compensator.network.seed', value)
    return s


FACTORS = {
    'wall_stiffness': ('wall stiffness K_e [N/m]', _path('plant.wall.stiffness')),
    'wall_slope': ('slope dx/dy of the wall (profile sloped when not 0)', _wall_slope),
    'wall_offset': ('wall position minus its nominal 0.5 m (the task still expects 0.5 m) [m]',
                    _wall_offset),
    'desired_force': ('F_d [N]', _path('task.desired_force')),
    'force_profile': ('shape of F_d(t): constant, steps, ramp', _path('task.force_profile')),
    'force_change': ('change of F_d in the steps and ramp profiles [N]',
                     _path('task.force_change')),
    'y_amplitude': ('amplitude of the y sinusoid [m]', _path('task.amplitude')),
    'y_frequency': ('frequency of the y sinusoid [Hz]', _path('task.frequency')),
    'y_centre': ('y of the start and of the centre of the y task [m]', _y_centre),
    'approach_speed': ('peak approach speed of the task in x [m/s]', _approach_speed),
    'model_kind': ('controller model family: rigid_body, diagonal, identity',
                   _path('controller.model.kind')),
    'model_inertia_scale': ('factor on the controller model D-hat',
                            _path('controller.model.inertia_scale')),
    'model_bias_scale': ('factor on the controller model h-hat (rigid_body)',
                         _path('controller.model.bias_scale')),
    'viscous_friction': ('viscous friction of both joints [N m s/rad]',
                         _both_joints('plant.friction.viscous')),
    'coulomb_friction': ('Coulomb friction of both joints [N m]',
                         _both_joints('plant.friction.coulomb')),
    'noise_std': ('force-sensor noise standard deviation [N]',
                  _path('plant.sensor.force_noise_std')),
    'payload': ('payload carried by link 2, unknown to the controller [kg]', _payload),
    'tilt': ("tilt of the arm's plane about x (gravity 9.81 sin(tilt) along -y) [deg]", _tilt),
    'sensor_bias': ('force-sensor bias along x [N]',
                    lambda s, v: replace_path(s, 'plant.sensor.force_bias', (v, 0.0))),
    'latency': ('reference latency [control steps]', _path('latency')),
    'seed': ('seed of the network weights and of the sensor noise', _seed),
}
"""name -> (description, apply(scenario, value) -> scenario) of every named factor."""


def with_factors(base, factors):
    """Return ``base`` with ``factors`` applied in order: {factor name or dotted path: value}.

    A name of ``FACTORS`` applies that factor; anything else is a dotted path into the
    scenario (``plant.wall.stiffness``, ``compensator.network.learning_rates``). Raises
    ValueError naming the key for an unknown factor, a wrong path or a bad value.
    """
    s = base
    for key, value in factors.items():
        try:
            s = FACTORS[key][1](s, value) if key in FACTORS else replace_path(s, key, value)
        except KeyError as exc:
            raise ValueError(f'{key}: no such factor or parameter ({exc.args[0]})') from None
        except (ValueError, TypeError) as exc:
            raise ValueError(f'{key} = {value!r}: {exc}') from None
    return s
