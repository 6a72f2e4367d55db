"""The compensated claims hold for nearby learning constants and other seeds (tuning study).

The whole suite (walls, forces, models, latency, noise, long runs) is the robustness study
(config/studies/robustness.yaml); these tests keep the published claims honest near the
default: every learning constant of the default law (method 'repetitive') scaled by 0.7 and
1.3, seeds 1-3.
"""

import itertools

import numpy as np
import pytest

from nnref.core.scenarios import CELLS, scenario, with_factors
from nnref.core.simulation import simulate


def _errors(result):
    """Return (RMS force error over the last second [N], RMS y error after 0.5 s [m])."""
    t = result.t
    f_err = result.desired_force - result.force[:, 0]
    y_err = result.desired[:, 1] - result.tool[:, 1]
    return (float(np.sqrt(np.mean(f_err[t >= t[-1] - 1.0] ** 2))),
            float(np.sqrt(np.mean(y_err[t >= 0.5] ** 2))))


@pytest.fixture(scope='module')
def cell_errors():
    return {cell: _errors(simulate(scenario(cell), 5.0)) for cell in set(CELLS.values())}


CONSTANTS = ('initial_kappa', 'tracker_leak', 'map_rates', 'map_share', 'memory_rates',
             'rescue_limit')
VARIANTS = [(preset, seed, name, scale) for preset in CELLS for seed, name, scale in
            [(1, None, 1.0), (2, None, 1.0), (3, None, 1.0)]
            + list(itertools.product((1,), CONSTANTS, (0.7, 1.3)))]


def _scaled(value, scale):
    return tuple(v * scale for v in value) if isinstance(value, tuple) else value * scale


@pytest.mark.slow
@pytest.mark.parametrize('preset, seed, name, scale', VARIANTS)
def test_targets_hold_for_seeds_and_constants_within_30_percent(preset, seed, name, scale,
                                                                cell_errors):
    """Seeds 1-3; each learning constant scaled by 0.7 / 1.3: the issue-13 targets hold.

    Force RMS over the last second <= min(0.5 N, uncompensated) (harsh: also >= 10x better),
    y RMS after 0.5 s <= min(0.5 mm, 0.2 x uncompensated), no trip, no contact loss.
    """
    base = scenario(preset)
    factors = {'seed': seed}
    if name is not None:
        value = getattr(base.compensator.repetitive, name)
        factors[f'compensator.repetitive.{name}'] = _scaled(value, scale)
    result = simulate(with_factors(base, factors), 5.0)
    force, y = _errors(result)
    u_force, u_y = cell_errors[CELLS[preset]]
    assert force <= min(0.5, u_force), (force, u_force)
    if preset == 'unknown_model_compensated':
        assert force * 10.0 <= u_force, (force, u_force)
    assert y <= min(0.5e-3, 0.2 * u_y), (y, u_y)
    assert result.outcome.divergence_trips == [] and result.outcome.contact_losses == 0


@pytest.mark.slow
@pytest.mark.parametrize('preset', sorted(CELLS))
def test_learning_stays_stable_over_20_seconds(preset):
    """No divergence or drift over 20 s with the default compensator."""
    result = simulate(scenario(preset), 20.0)
    force, y = _errors(result)
    assert np.all(np.isfinite(result.tau))
    assert force <= 0.5 and y <= 0.5e-3, (force, y)
    assert result.outcome.divergence_trips == [] and result.outcome.contact_losses == 0
