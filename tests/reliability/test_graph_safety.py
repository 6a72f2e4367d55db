"""In-process graph with safety limits that bind: the nodes decide exactly as the core does."""

from dataclasses import replace

import numpy as np

from nnref.core.compensator import CompensatorConfig
from nnref.core.controller import ControllerConfig
from nnref.core.network import NetworkConfig
from nnref.core.protective_stop import ProtectiveStopConfig
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate
from nnref.core.supervisor import SafetyConfig
from nnref.nodes.graph.in_process import run_graph

FIELDS = ('q', 'qd', 'force', 'tau', 'phi')


def _assert_equal(run, core):
    diff = {f: float(np.max(np.abs(getattr(run.result, f) - getattr(core, f)))) for f in FIELDS}
    assert max(diff.values()) <= 1e-9, diff


def test_protective_stop_in_the_graph_equals_the_core():
    """A 30 N force limit (nominal impact peaks at ~45 N): same stop, same run, reported."""
    run = run_graph('nominal', 1.0, timeout=60.0,
                    overrides={'controller': {'safety.stop.force_limit': 30.0}})
    preset = scenario('nominal')
    core = simulate(replace(preset, controller=ControllerConfig(safety=SafetyConfig(
        stop=ProtectiveStopConfig(force_limit=30.0)))), 1.0)
    _assert_equal(run, core)
    counters = run.counters['controller']
    assert counters['protective_stop'] == 1
    first = int(np.argmax(core.force[:, 0] > 30.0))
    assert counters['protective_stop_steps'] == 200 - first
    assert run.result.force[first + 100:, 0].max() < 1.0  # backed off the wall


def test_divergence_guard_in_the_graph_equals_the_core():
    """A learning rate 10^4 times too large trips the guard; graph and core agree."""
    rates = [10.0, 10.0]
    run = run_graph('compensated', 1.0, timeout=60.0,
                    overrides={'compensator': {'method': 'paper',
                                               'network.learning_rates': rates}})
    preset = scenario('compensated')
    core = simulate(replace(preset, compensator=CompensatorConfig(
        method='paper', network=NetworkConfig(learning_rates=tuple(rates)))), 1.0)
    _assert_equal(run, core)
    counters = run.counters['compensator']
    assert counters['divergence_trips'] == 1
    assert np.all(np.isfinite(run.result.tau)) and run.result.force[:, 0].max() < 100.0


def test_tight_envelope_in_the_graph_equals_the_core():
    """A tight correction envelope clamps in both, counted in the compensator's diagnostics."""
    bounds = {'envelope.max_correction': [0.005, 0.05], 'envelope.max_rate': [0.0005, 0.005]}
    run = run_graph('compensated', 1.0, timeout=60.0, overrides={'compensator': bounds})
    from nnref.core.envelope import EnvelopeConfig

    core = simulate(replace(scenario('compensated'), compensator=CompensatorConfig(
        envelope=EnvelopeConfig(max_correction=(0.005, 0.05), max_rate=(0.0005, 0.005)))),
        1.0)
    _assert_equal(run, core)
    counters = run.counters['compensator']
    assert counters['corrections_clamped'] > 0 and counters['correction_rate_clamped'] > 0
    assert np.all(np.abs(run.result.phi) <= np.array([0.005, 0.05]))
