"""Closed-loop simulation: determinism, lockstep order and the scenario presets (Sec. V)."""

from dataclasses import fields, replace

import numpy as np
import pytest

from nnref.core.plant import SensorConfig
from nnref.core.scenarios import CELLS, scenario, SCENARIO_NAMES
from nnref.core.simulation import ClosedLoop, simulate, SimulationResult

ARRAYS = [f.name for f in fields(SimulationResult)]


def y_rms_after(result, t0=0.5):
    """Return the RMS of y_d - y after t0 [m]."""
    late = result.t > t0
    err = result.desired[late, 1] - result.tool[late, 1]
    return float(np.sqrt(np.mean(err * err)))


def test_same_scenario_gives_identical_arrays():
    """Two runs of 'compensated' for 2 s are bitwise identical in every array."""
    a = simulate(scenario('compensated'), 2.0)
    b = simulate(scenario('compensated'), 2.0)
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_different_network_seed_gives_different_arrays():
    """Another initial-weight seed changes phi, the torque and the force history."""
    base = scenario('compensated')
    other = replace(base, compensator=replace(
        base.compensator, network=replace(base.compensator.network, seed=12345)))
    a, b = simulate(base, 2.0), simulate(other, 2.0)
    for name in ('phi', 'tau', 'force', 'reference'):
        assert not np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.desired, b.desired)


def test_noise_seed_is_deterministic():
    """With sensor noise the same plant seed repeats and another seed differs."""
    base = scenario('uncertain')
    noisy = replace(base, plant=replace(base.plant, sensor=SensorConfig(force_noise_std=0.2,
                                                                        seed=4)))
    other = replace(noisy, plant=replace(base.plant, sensor=SensorConfig(force_noise_std=0.2,
                                                                         seed=5)))
    assert np.array_equal(simulate(noisy, 1.0).force, simulate(noisy, 1.0).force)
    assert not np.array_equal(simulate(noisy, 1.0).force, simulate(other, 1.0).force)


def test_result_shapes_and_time_axis():
    """One row per control step at t_k = k T; the reference equals the task without network."""
    r = simulate(scenario('nominal'), 0.5)
    n = 100
    assert r.t.shape == (n,) and r.q.shape == (n, 2) and r.desired.shape == (n, 6)
    assert r.contact.dtype == bool
    assert np.array_equal(r.t, np.arange(n) * 0.005)
    assert np.array_equal(r.reference, r.desired)
    assert np.all(r.phi == 0.0)


def test_closed_loop_step_matches_simulate():
    """ClosedLoop.step reproduces simulate's torques (the same objects in the same order)."""
    loop = ClosedLoop(scenario('compensated'))
    taus = [loop.step()[4] for _ in range(60)]
    r = simulate(scenario('compensated'), 0.3)
    assert np.array_equal(np.array(taus), r.tau)


def test_uncertain_and_compensated_differ_only_in_compensator():
    """Each compensated preset is its cell (plant, controller, task) plus a compensator."""
    for compensated, cell in CELLS.items():
        u, c = scenario(cell), scenario(compensated)
        assert (u.plant, u.controller, u.task) == (c.plant, c.controller, c.task)
        assert u.compensator is None and c.compensator is not None
    assert set(SCENARIO_NAMES) == {'nominal', 'uncertain', 'compensated', 'unknown_model',
                                   'unknown_model_compensated'}
    with pytest.raises(ValueError, match='unknown scenario'):
        scenario('bogus')


@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_first_contact_at_about_013_s(name):
    """First contact (controller's contact decision) at 0.13 +- 0.03 s (paper Sec. V-B)."""
    r = simulate(scenario(name), 0.5)
    assert r.contact.any()
    first = r.t[np.argmax(r.contact)]
    assert 0.10 <= first <= 0.16
    assert not r.contact[r.t < 0.09].any()


def test_uncertainty_degrades_y_tracking_tenfold():
    """'uncertain' y RMS error after 0.5 s is at least 10x 'nominal' (Fig. 9 vs Fig. 6)."""
    nominal = y_rms_after(simulate(scenario('nominal'), 3.0))
    uncertain = y_rms_after(simulate(scenario('uncertain'), 3.0))
    assert uncertain >= 10.0 * nominal
    assert nominal < 1e-3


def test_nominal_force_tracks_desired():
    """Nominal scenario: mean |F_e - F_d| after 1 s below 0.05 N (Fig. 4)."""
    r = simulate(scenario('nominal'), 3.0)
    late = r.t > 1.0
    assert np.abs(r.force[late, 0] - r.desired_force[late]).mean() < 0.05
