"""The in-process graph in lockstep reproduces the ROS-free closed loop exactly."""

import numpy as np
import pytest

from nnref.core.scenarios import scenario, SCENARIO_NAMES
from nnref.core.simulation import simulate
from nnref.nodes.graph.in_process import run_graph

FIELDS = ('t', 'q', 'qd', 'force', 'tool', 'desired', 'reference', 'desired_force', 'tau',
          'phi')
DURATION = 1.0


def _max_difference(a, b):
    return {f: float(np.max(np.abs(getattr(a, f) - getattr(b, f)))) for f in FIELDS}


@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_graph_equals_core_simulation(name):
    """Every series on the topics equals the core's closed loop of the scenario to 1e-9."""
    run = run_graph(name, DURATION, timeout=60.0)
    core = simulate(scenario(name), DURATION)
    assert run.steps == len(core.t) == int(round(DURATION / 0.005))
    diff = _max_difference(run.result, core)
    assert max(diff.values()) <= 1e-9, diff
    # The run is not trivially equal: the robot moved and touched the wall.
    assert np.ptp(run.result.tool[:, 1]) > 0.01
    assert run.result.force[:, 0].max() > 15.0


def test_graph_is_repeatable_bit_for_bit():
    """Two lockstep runs of the compensated graph give identical arrays."""
    a = run_graph('compensated', 0.5, timeout=60.0).result
    b = run_graph('compensated', 0.5, timeout=60.0).result
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert np.any(a.phi != 0.0)


def test_compensator_with_learning_off_equals_no_compensator():
    """Compensator in mode 'off' republishes the raw trajectory: same run, bit for bit."""
    off = run_graph('compensated', 0.5, overrides={'compensator': {'mode': 'off'}},
                    timeout=60.0).result
    none = run_graph('uncertain', 0.5, timeout=60.0).result
    for f in FIELDS:
        assert np.array_equal(getattr(off, f), getattr(none, f)), f
    assert np.array_equal(off.reference, off.desired)


def test_single_threaded_executor_gives_the_same_run():
    """The executor choice does not change the lockstep result."""
    a = run_graph('compensated', 0.3, executor='single', timeout=60.0).result
    b = run_graph('compensated', 0.3, executor='events', timeout=60.0).result
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
