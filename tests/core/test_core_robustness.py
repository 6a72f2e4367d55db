"""The compensated claims hold for nearby learning rates and other seeds (tuning study)."""

import dataclasses
import itertools

import numpy as np
import pytest

from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate


def _errors(result):
    """Return (RMS force error over the last second [N], RMS y error after 0.5 s [m])."""
    t = result.t
    f_err = result.desired_force - result.force[:, 0]
    y_err = result.desired[:, 1] - result.tool[:, 1]
    return (float(np.sqrt(np.mean(f_err[t >= t[-1] - 1.0] ** 2))),
            float(np.sqrt(np.mean(y_err[t >= 0.5] ** 2))))


@pytest.fixture(scope='module')
def uncertain_errors():
    return _errors(simulate(scenario('uncertain'), 5.0))


VARIANTS = [(seed, scale) for seed, scale in itertools.product(
    (1, 2, 3), ((1.0, 1.0), (0.7, 1.0), (1.3, 1.0), (1.0, 0.7), (1.0, 1.3)))]


@pytest.mark.slow
@pytest.mark.parametrize('seed, scale', VARIANTS)
def test_claims_hold_for_seeds_and_learning_rates_within_30_percent(seed, scale,
                                                                    uncertain_errors):
    """Seeds 1-3 x (eta_p, eta_f) scaled by 0.7 / 1.3: force and y claims of the demo hold."""
    preset = scenario('compensated')
    net = preset.compensator.network
    rates = tuple(r * s for r, s in zip(net.learning_rates, scale))
    compensator = dataclasses.replace(
        preset.compensator, network=dataclasses.replace(net, seed=seed, learning_rates=rates))
    result = simulate(dataclasses.replace(preset, compensator=compensator), 5.0)
    force, y = _errors(result)
    first_contact = result.t[np.argmax(result.force[:, 0] > 0.5)]
    assert 0.10 <= first_contact <= 0.16
    assert force <= 1.0 and force * 5.0 <= uncertain_errors[0], (force, uncertain_errors)
    assert y <= 1e-3 and y * 5.0 <= uncertain_errors[1], (y, uncertain_errors)


@pytest.mark.slow
def test_learning_stays_stable_over_20_seconds():
    """No divergence or drift over 20 s with the default compensator."""
    result = simulate(scenario('compensated'), 20.0)
    force, y = _errors(result)
    assert np.all(np.isfinite(result.tau))
    assert force <= 0.3 and y <= 1e-3, (force, y)
