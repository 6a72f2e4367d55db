"""The plant: energy conservation, integration accuracy, wall and sensor (eqs. 1-2, 6)."""

from dataclasses import replace

import numpy as np
import pytest

from nnref.core.friction import JointFriction
from nnref.core.model import TwoLinkParameters
from nnref.core.plant import Plant, PlantConfig, SensorConfig
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate
from nnref.core.wall import Wall

STEPS_10S = 2000


def run_unforced(config, state, steps=STEPS_10S):
    """Integrate with zero torque from ``state``; return (initial energy, energies, max F_x)."""
    plant = Plant(config)
    plant.state = state
    e0 = plant.energy()
    energies, f_max = [], 0.0
    for _ in range(steps):
        plant.step((0.0, 0.0))
        energies.append(plant.energy())
        f_max = max(f_max, plant.true_contact_force()[0])
    return e0, np.array(energies), f_max


def into_wall_state(config, tool_velocity):
    """Return the initial state (q, qd) at the plant's start with the given tool velocity."""
    plant = Plant(config)
    q1, q2 = plant.state[:2]
    qd = np.linalg.solve(plant.arm.jacobian((q1, q2)), tool_velocity)
    return (q1, q2, float(qd[0]), float(qd[1]))


@pytest.mark.parametrize('arm', [TwoLinkParameters(), TwoLinkParameters(mass_model='point'),
                                 TwoLinkParameters(gravity=9.81)],
                         ids=['rod', 'point', 'rod-gravity'])
def test_free_motion_conserves_energy(arm):
    """No friction, no contact, no torque: T + V is constant over 10 s to 1e-6 relative."""
    config = PlantConfig(arm=arm, wall=Wall(position=2.0))
    e0, energies, f_max = run_unforced(config, (0.3, 1.0, 3.0, -5.0))
    assert f_max == 0.0
    assert e0 > 1.0
    assert np.abs(energies - e0).max() / e0 < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize('wall', [Wall(), Wall(profile='sloped', slope=0.3)],
                         ids=['flat', 'sloped'])
def test_elastic_wall_conserves_energy(wall):
    """Wall only (no friction, no torque), tool thrown into it at 0.6 m/s: energy conserved.

    Kinetic + elastic energy K_e d^2 / 2 stays constant over 10 s (several impacts, peak force
    about 150 N) to 1e-6 relative. The contact force has a kink at d = 0 that reduces RK4 to
    low order across an impact, so this test integrates with 200 sub-steps (h = 25 us); the
    default 10 sub-steps reach about 1e-4 relative at this impact speed (checked below).
    """
    config = PlantConfig(wall=wall, substeps=200)
    state = into_wall_state(config, [0.6, 0.3])
    e0, energies, f_max = run_unforced(config, state)
    assert f_max > 100.0
    assert np.abs(energies - e0).max() / e0 < 1e-6


def test_elastic_wall_energy_at_default_substeps():
    """With the default 10 sub-steps the impact energy error stays below 2e-4 relative."""
    config = PlantConfig()
    e0, energies, f_max = run_unforced(config, into_wall_state(config, [0.6, 0.3]))
    assert f_max > 100.0
    assert np.abs(energies - e0).max() / e0 < 2e-4


def test_friction_dissipates_energy():
    """Joint friction only removes energy (monotone non-increasing T with zero torque)."""
    config = PlantConfig(wall=Wall(position=2.0),
                         friction=JointFriction(viscous=(0.5, 0.2), coulomb=(0.3, 0.1)))
    e0, energies, _ = run_unforced(config, (0.3, 1.0, 3.0, -5.0), steps=400)
    assert np.all(np.diff(np.concatenate([[e0], energies])) <= 1e-12)
    assert energies[-1] < 0.5 * e0


@pytest.mark.parametrize('name', ['nominal', 'uncertain', 'compensated'])
def test_contact_force_converged_against_fine_integration(name):
    """Default 10 sub-steps vs 200 sub-steps: max |F_e error| over 3 s below 0.01 N."""
    sc = scenario(name)
    coarse = simulate(sc, 3.0)
    fine = simulate(replace(sc, plant=replace(sc.plant, substeps=200)), 3.0)
    assert coarse.force[:, 0].max() > 20.0
    assert np.abs(coarse.force - fine.force).max() < 0.01


def test_flat_wall_force_is_stiffness_times_penetration():
    """F_e = (K_e (x - X_e), 0) in contact and zero out of contact (eq. 6, F_e = -K_e E)."""
    wall = Wall(position=0.5, stiffness=10000.0)
    assert wall.contact_force(0.502, 0.1) == pytest.approx((20.0, 0.0), abs=1e-12)
    assert wall.contact_force(0.5, 0.1) == (0.0, 0.0)
    assert wall.contact_force(0.49, 0.1) == (0.0, 0.0)


@pytest.mark.parametrize('wall', [Wall(profile='sloped', slope=0.4, position=0.45),
                                  Wall(profile='sinusoidal', amplitude=0.01, wavelength=0.1)],
                         ids=['sloped', 'sinusoidal'])
def test_profiled_wall_force_is_normal_with_penetration_magnitude(wall):
    """On non-flat profiles F_e = K_e d n with d the normal penetration, n the unit normal."""
    for y in np.linspace(-0.1, 0.1, 21):
        s, ds = wall.surface(y)
        eps = 1e-7
        assert ds == pytest.approx((wall.surface(y + eps)[0] - wall.surface(y - eps)[0])
                                   / (2 * eps), abs=1e-6)
        x = s + 0.003
        fx, fy = wall.contact_force(x, y)
        normal = np.array([1.0, -ds]) / np.hypot(1.0, ds)
        d = (x - s) / np.hypot(1.0, ds)
        assert np.allclose([fx, fy], wall.stiffness * d * normal, rtol=1e-12, atol=1e-12)
        assert wall.contact_force(s - 1e-4, y) == (0.0, 0.0)


def test_sloped_wall_force_is_gradient_of_its_energy():
    """For the flat and sloped walls F_e = grad(K_e d^2 / 2) (so the wall is conservative)."""
    wall = Wall(profile='sloped', slope=0.3, position=0.45)
    h = 1e-7
    for x, y in ((0.47, 0.02), (0.46, -0.03), (0.5, 0.1)):
        grad = [(wall.potential_energy(x + h, y) - wall.potential_energy(x - h, y)) / (2 * h),
                (wall.potential_energy(x, y + h) - wall.potential_energy(x, y - h)) / (2 * h)]
        assert np.allclose(wall.contact_force(x, y), grad, rtol=1e-6, atol=1e-6)


def test_sensor_noise_is_seeded_and_reset():
    """Sensor noise repeats for the same seed, differs for another, restarts on reset()."""
    def readings(seed):
        plant = Plant(PlantConfig(sensor=SensorConfig(force_noise_std=0.5, seed=seed)))
        return [plant.measure().force for _ in range(5)]

    assert readings(3) == readings(3)
    assert readings(3) != readings(4)
    plant = Plant(PlantConfig(sensor=SensorConfig(force_noise_std=0.5, seed=3)))
    first = [plant.measure().force for _ in range(3)]
    plant.reset()
    assert [plant.measure().force for _ in range(3)] == first
    assert Plant().measure().force == (0.0, 0.0)


def test_plant_starts_at_rest_at_initial_position():
    """reset() puts the tool at initial_position at rest, time 0; step advances time."""
    plant = Plant(PlantConfig(initial_position=(0.42, 0.07)))
    x, y = plant.arm.forward_kinematics(plant.state[:2])
    assert (x, y) == pytest.approx((0.42, 0.07), abs=1e-12)
    assert plant.state[2:] == (0.0, 0.0)
    assert plant.state[1] > 0.0
    plant.step((0.1, 0.0))
    assert plant.time == pytest.approx(0.005)
    assert plant.measure().effort == (0.1, 0.0)
    with pytest.raises(ValueError, match='non-finite'):
        plant.step((float('nan'), 0.0))
