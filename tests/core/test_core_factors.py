"""The scenario factors of the robustness suite do what they say; simulate() reports events."""

import math

import numpy as np
import pytest

from nnref.core.controller import ControllerConfig, ImpedanceController, NominalModel
from nnref.core.model import TwoLinkArm
from nnref.core.plant import Plant
from nnref.core.scenarios import FACTORS, scenario, with_factors
from nnref.core.signals import ReferencePoint
from nnref.core.simulation import ClosedLoop, simulate
from nnref.core.trajectory import TaskConfig, TaskTrajectory


def _rms_last_second(result):
    t = result.t
    error = result.desired_force - result.force[:, 0]
    return float(np.sqrt(np.mean(error[t >= t[-1] - 1.0] ** 2)))


@pytest.mark.parametrize('latency', [1, 2, 3])
def test_latency_delays_the_reference_by_exactly_that_many_steps(latency):
    """With latency d the controller uses at step k the reference published at step k - d."""
    loop = ClosedLoop(with_factors(scenario('uncertain'), {'latency': latency}))
    published = []
    for k in range(300):
        _, _, used, _, tau = loop.step()
        published.append(loop.published)
        if k < latency:
            assert tau == (0.0, 0.0)  # nothing has reached the controller yet
        else:
            assert loop.supervisor.reference == published[k - latency], k
    assert loop.supervisor.guard.rejections == {}


def test_latency_zero_is_lockstep_bit_for_bit():
    """Latency 0 is the lockstep loop (the reference of step k is used at step k)."""
    a = simulate(scenario('compensated'), 1.0)
    b = simulate(with_factors(scenario('compensated'), {'latency': 0}), 1.0)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.reference, b.reference)


def test_wall_offset_moves_first_contact():
    """A wall 5 mm further away is touched later, one 5 mm closer earlier."""
    times = {}
    for offset in (-0.005, 0.0, 0.005):
        s = with_factors(scenario('nominal'), {'wall_offset': offset})
        assert s.plant.wall.position == pytest.approx(0.5 + offset)
        assert s.task.environment_estimate == 0.505  # the task does not know
        times[offset] = simulate(s, 0.5).outcome.first_contact
    assert times[-0.005] < times[0.0] < times[0.005]


def test_wall_stiffness_and_slope():
    """Stiffness sets K_e; a slope switches the wall to the sloped profile."""
    s = with_factors(scenario('nominal'), {'wall_stiffness': 1000.0, 'wall_slope': 0.2})
    assert s.plant.wall.stiffness == 1000.0
    assert (s.plant.wall.profile, s.plant.wall.slope) == ('sloped', 0.2)
    flat = with_factors(s, {'wall_slope': 0.0})
    assert (flat.plant.wall.profile, flat.plant.wall.slope) == ('flat', 0.0)
    x = 0.51
    fx, fy = Plant(s.plant).wall.contact_force(x, 0.05)
    assert fx == pytest.approx(1000.0 * (x - 0.5 - 0.2 * 0.05) / (1 + 0.04))
    assert fy == pytest.approx(-0.2 * fx)


def test_y_centre_moves_robot_and_task_together():
    """The y centre is where the robot starts and where the sinusoid is centred."""
    s = with_factors(scenario('uncertain'), {'y_centre': 0.1})
    assert s.plant.initial_position == (0.48, 0.1) and s.task.start == (0.48, 0.1)
    r = simulate(s, 0.5)
    assert abs(r.tool[0, 1] - 0.1) < 1e-12
    assert np.mean(r.desired[:, 1]) == pytest.approx(0.1, abs=0.05)


def test_task_factors():
    """Amplitude, frequency, approach speed and the F_d profiles."""
    s = with_factors(scenario('nominal'), {'y_amplitude': 0.02, 'y_frequency': 1.0,
                                           'approach_speed': 0.1})
    task = TaskTrajectory(s.task)
    assert task.sample(1.25).y == pytest.approx(0.02)  # a quarter period of 1 Hz
    assert s.task.approach_duration == pytest.approx(1.875 * 0.025 / 0.1)
    peak = max(task.sample(t).vx for t in np.linspace(0.0, s.task.approach_duration, 201))
    assert peak == pytest.approx(0.1, rel=1e-3)
    steps = TaskTrajectory(TaskConfig(force_profile='steps', force_change=5.0,
                                      force_change_time=1.0, force_change_duration=0.5))
    assert [steps.desired_force(t) for t in (0.9, 1.1, 1.6, 2.1)] == [20.0, 25.0, 20.0, 25.0]
    ramp = TaskTrajectory(TaskConfig(force_profile='ramp', force_change=-10.0,
                                     force_change_time=1.0, force_change_duration=2.0))
    assert [ramp.desired_force(t) for t in (0.5, 2.0, 3.0, 9.0)] == [20.0, 15.0, 10.0, 10.0]


def test_friction_noise_bias_and_seed_factors():
    """Friction on both joints; sensor noise and bias; one seed for noise and network."""
    s = with_factors(scenario('compensated'), {'viscous_friction': 5.0, 'coulomb_friction': 2.0,
                                               'noise_std': 0.5, 'sensor_bias': 1.5,
                                               'seed': 7})
    assert s.plant.friction.viscous == (5.0, 5.0) and s.plant.friction.coulomb == (2.0, 2.0)
    assert s.plant.sensor.seed == 7 and s.compensator.network.seed == 7
    r = simulate(with_factors(s, {'noise_std': 0.0}), 0.5)
    assert np.allclose(r.force[:, 0] - r.true_force[:, 0], 1.5, atol=1e-12)
    noisy = simulate(s, 0.5)
    residual = noisy.force[:, 0] - noisy.true_force[:, 0] - 1.5
    assert 0.4 < np.std(residual) < 0.6


@pytest.mark.parametrize('kind', ['rigid_body', 'diagonal', 'identity'])
def test_model_families_and_scales(kind):
    """The torque D-hat qdd + h-hat + J^T F: D-hat and h-hat scale separately in every family."""
    q, qd, force = (0.3, 1.2), (0.4, -0.7), (3.0, 0.5)
    ref = ReferencePoint(0.5, 0.05, 0.01, 0.02, 0.1, -0.2)

    def torque(scale, bias):
        model = NominalModel(kind=kind, inertia_scale=scale, bias_scale=bias)
        return np.array(ImpedanceController(ControllerConfig(model=model)).compute(
            q, qd, force, ref, 20.0))

    arm = TwoLinkArm()
    jt_f = arm.jacobian(q).T @ np.array(force)
    h = arm.bias(q, qd) if kind == 'rigid_body' else np.zeros(2)
    base = torque(1.0, 1.0) - jt_f - h  # = D-hat qdd
    assert np.allclose(torque(0.5, 1.0) - jt_f - h, 0.5 * base, atol=1e-9)
    assert np.allclose(torque(1.0, 0.0) - jt_f, base, atol=1e-9)


def test_every_named_factor_applies():
    """Each FACTORS entry changes the scenario (no silent no-op)."""
    values = {'wall_stiffness': 2000.0, 'wall_slope': 0.1, 'wall_offset': 0.005,
              'desired_force': 10.0, 'force_profile': 'ramp', 'force_change': 5.0,
              'y_amplitude': 0.03, 'y_frequency': 0.25, 'y_centre': 0.05,
              'approach_speed': 0.05, 'model_kind': 'identity', 'model_inertia_scale': 0.7,
              'model_bias_scale': 0.0, 'viscous_friction': 1.0, 'coulomb_friction': 1.0,
              'noise_std': 0.1, 'sensor_bias': 0.2, 'latency': 2, 'seed': 3, 'payload': 2.0,
              'tilt': 10.0}
    assert set(values) == set(FACTORS)
    base = scenario('compensated')
    for name, value in values.items():
        assert with_factors(base, {name: value}) != base, name


def test_bad_factors_name_the_key():
    """Unknown factors, wrong paths and bad values are one-line ValueErrors naming the key."""
    base = scenario('compensated')
    for factors, expected in (({'wall_stifness': 1.0}, 'wall_stifness'),
                              ({'plant.wall.stifness': 1.0}, 'plant.wall.stifness'),
                              ({'wall_stiffness': -5.0}, 'wall_stiffness = -5.0'),
                              ({'latency': 1.5}, 'latency'),
                              ({'compensator.mode': 'maybe'}, 'compensator.mode')):
        with pytest.raises(ValueError, match=expected.replace('.', r'\.')) as info:
            with_factors(base, factors)
        assert '\n' not in str(info.value)
    with pytest.raises(ValueError, match='not present'):
        with_factors(scenario('uncertain'), {'compensator.mode': 'off'})


def test_outcome_reports_divergence_stop_and_rejections():
    """simulate() tells what happened: a tripped guard, a latched stop, rejections."""
    wild = with_factors(scenario('compensated'),
                        {'compensator.method': 'paper',
                         'compensator.network.learning_rates': (10.0, 10.0)})
    outcome = simulate(wild, 1.0).outcome
    assert outcome.divergence_trips and outcome.divergence_trips[0] < 0.2
    assert outcome.divergence_reason
    stop = with_factors(scenario('nominal'), {'controller.safety.stop.force_limit': 30.0})
    outcome = simulate(stop, 1.0).outcome
    assert outcome.stopped_at is not None and 0.1 < outcome.stopped_at < 0.2
    assert '30.0 N' in outcome.stop_reason
    clean = simulate(scenario('compensated'), 1.0).outcome
    assert clean.divergence_trips == [] and clean.stopped_at is None
    assert clean.rejections == {} and clean.contact_losses == 0
    assert math.isclose(clean.first_contact, 0.125, abs_tol=0.011)


def test_harsh_preset_degrades_force_by_at_least_5_newton():
    """unknown_model: the uncompensated RMS force error over the last second is >= 5 N."""
    harsh = simulate(scenario('unknown_model'), 5.0)
    assert _rms_last_second(harsh) >= 5.0
    assert _rms_last_second(simulate(scenario('uncertain'), 5.0)) < 1.0  # the mild case
