"""The compiled plant kernel (_rk4.c) against its Python reference: bit for bit equal."""

from dataclasses import replace
import random

import pytest

from nnref.core import plant as plant_module
from nnref.core.friction import JointFriction
from nnref.core.model import TwoLinkParameters
from nnref.core.plant import Plant, PlantConfig
from nnref.core.scenarios import scenario
from nnref.core.simulation import ClosedLoop
from nnref.core.wall import Wall

WALLS = {
    'flat': Wall(),
    'sloped': Wall(profile='sloped', slope=0.3),
    'sloped-0': Wall(profile='sloped', slope=0.0),
    'sinusoidal': Wall(profile='sinusoidal', amplitude=0.01, wavelength=0.1),
}


def test_the_installed_package_has_the_compiled_kernel():
    """The build compiles _rk4.c; a silent fallback to Python would only be slower."""
    assert plant_module._rk4 is not None
    assert Plant().kernel == 'c'
    assert Plant(kernel='python').kernel == 'python'


def test_unknown_kernel_is_refused():
    """A misspelt kernel name is an error, not a fallback."""
    with pytest.raises(ValueError, match='kernel must be one of'):
        Plant(kernel='fortran')


@pytest.mark.parametrize('wall', list(WALLS.values()), ids=list(WALLS))
@pytest.mark.parametrize('substeps', [1, 10, 37])
def test_random_torques_give_identical_states(wall, substeps):
    """Random torques (arm thrown into the wall and away): every state equal, bit for bit."""
    config = PlantConfig(wall=wall, substeps=substeps, arm=TwoLinkParameters(gravity=9.81),
                         friction=JointFriction(viscous=(0.7, 0.4), coulomb=(1.5, 0.8)))
    c, py = Plant(config, kernel='c'), Plant(config, kernel='python')
    rng = random.Random(substeps)
    in_contact = 0
    for _ in range(1500):
        tau = (rng.uniform(-40.0, 40.0), rng.uniform(-40.0, 40.0))
        c.step(tau)
        py.step(tau)
        assert c.state == py.state
        in_contact += c.true_contact_force()[0] > 0.0
    assert in_contact > 10  # the contact branch of the kernel was exercised


@pytest.mark.parametrize('name', ['nominal', 'uncertain', 'compensated'])
@pytest.mark.parametrize('wall', ['flat', 'sinusoidal'])
def test_closed_loop_is_identical_with_either_kernel(name, wall):
    """The whole closed loop (controller, compensator) runs the same 2 s with either kernel."""
    sc = scenario(name)
    sc = replace(sc, plant=replace(sc.plant, wall=WALLS[wall]))
    loops = [ClosedLoop(sc, plant_kernel=k) for k in ('c', 'python')]
    for _ in range(400):
        taus = [loop.step()[4] for loop in loops]
        assert taus[0] == taus[1]
        assert loops[0].plant.state == loops[1].plant.state
    assert loops[0].controller.in_contact


def test_kernel_rejects_malformed_arguments():
    """The kernel checks its arguments instead of reading garbage."""
    p = Plant()
    model = plant_module._rk4.model(_constants(p))
    with pytest.raises(TypeError, match='state must be a tuple of 4'):
        plant_module._rk4.step((0.0, 0.0), 0.0, 0.0, model)
    with pytest.raises(TypeError, match='model must be what _rk4.model'):
        plant_module._rk4.step(p.state, 0.0, 0.0, (1.0,) * 20)
    with pytest.raises(TypeError):
        plant_module._rk4.step(p.state, 'x', 0.0, model)


def _constants(p):
    return plant_module.kernel_constants(p.arm, p.friction, p.wall,
                                         p.config.period / p.config.substeps,
                                         p.config.substeps)


@pytest.mark.parametrize('change, error', [
    (lambda c: c.pop('stiffness'), "constant 'stiffness' is missing"),
    (lambda c: c.update(stifness=1.0), "unknown constant 'stifness'"),
    (lambda c: c.update(profile='wavy'), "'profile' must be one of"),
    (lambda c: c.update(profile=0.0), "'profile' must be one of"),
    (lambda c: c.update(substeps=0), "'substeps' must be an integer"),
    (lambda c: c.update(h='fast'), "constant 'h' must be a float"),
])
def test_kernel_model_takes_its_constants_by_name(change, error):
    """Every constant is given by name: a missing, unknown or mistyped one is refused."""
    constants = _constants(Plant())
    plant_module._rk4.model(constants)  # complete: accepted
    change(constants)
    with pytest.raises((KeyError, TypeError, ValueError), match=error):
        plant_module._rk4.model(constants)
