"""The fast path (nnref.core.fused, numba) against the reference path (the objects, plain Python).

The kernels are the same functions on both paths: compiled by numba in one, run by CPython in
the other. These tests prove they compute the same, bit for bit: single kernels on random
inputs, and whole closed-loop runs of every preset and of a sample of the robustness suite's
points (the guard trips, the protective stop latches, reference latency 1-3, sensor noise).
"""

from dataclasses import fields, replace
import math
from pathlib import Path
import random

import numba
import numpy as np
import pytest

from nnref.core.friction import JointFriction
from nnref.core.kernel import column_dot, dot, dot_first, sum_of_squares
from nnref.core.laws import registry, repetitive
from nnref.core.laws.base import Law
from nnref.core.model import TwoLinkParameters
from nnref.core.network import (
    forward,
    momentum_step,
    NetworkConfig,
    NeuralNetwork,
    nlms_steps,
    weight_norm,
)
from nnref.core.plant import Plant, PlantConfig, rk4_step
from nnref.core.scenarios import scenario, SCENARIO_NAMES, with_factors
from nnref.core.simulation import ClosedLoop, SERIES, simulate
from nnref.core.wall import Wall
from nnref.study.plan import plan_runs, unique_simulations
from nnref.study.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
WALLS = {
    'flat': Wall(),
    'sloped': Wall(profile='sloped', slope=0.3),
    'sloped-0': Wall(profile='sloped', slope=0.0),
    'sinusoidal': Wall(profile='sinusoidal', amplitude=0.01, wavelength=0.1),
}
NETWORKS = {
    'paper': NetworkConfig(),
    'other-shape': NetworkConfig(inputs=3, hidden=11, outputs=4,
                                 learning_rates=(0.1, 0.2, 0.05, 0.3)),
    'large-weights': NetworkConfig(init_scale=2.0, seed=9),
}


@pytest.fixture(scope='module')
def jit():
    """Return numba.njit after the fused module registered the kernels with numba."""
    import nnref.core.fused  # noqa: F401 - registers every kernel
    return numba.njit


def assert_same_run(a, b):
    """Every series and the outcome of two SimulationResults are equal, bit for bit."""
    for name in SERIES:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for f in fields(a.outcome):
        assert getattr(a.outcome, f.name) == getattr(b.outcome, f.name), f.name


def test_compiled_sums_add_as_sum_does(jit):
    """The compiled dot, dot_first, column_dot and sum_of_squares equal CPython's sum exactly.

    Terms over 32 decades, cancelling ones, -0.0: the Neumaier sum of 3.12+ included.
    """
    compiled = [jit(lambda a, b: dot(a, b)), jit(lambda a, rows, i: column_dot(a, rows, i)),
                jit(lambda rows, more: sum_of_squares(rows, more)),
                jit(lambda a, b, n: dot_first(a, b, n))]
    rng = random.Random(4)
    for _ in range(2000):
        n, m = rng.randint(1, 12), rng.randint(1, 5)
        a = [rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-16, 16) for _ in range(n)]
        b = [rng.choice((1.0, -1.0, 0.5, rng.uniform(-2.0, 2.0))) for _ in range(n)]
        rows = [[rng.choice((x, -x, 1e-300)) for x in b] for _ in range(m)]
        expected = sum(x * y for x, y in zip(a, b))
        assert dot(a, b) == compiled[0](np.array(a), np.array(b)) == expected
        k = rng.randint(1, n)
        expected = sum(x * y for x, y in zip(a[:k], b))
        assert dot_first(a, b, k) == compiled[3](np.array(a), np.array(b), k) == expected
        i = rng.randrange(n)
        expected = sum(x * row[i] for x, row in zip(a, rows))
        assert column_dot(a[:m], rows, i) == compiled[1](np.array(a[:m]), np.array(rows), i)
        assert column_dot(a[:m], rows, i) == expected
        expected = sum(sum(x * x for x in row) for row in [a] + rows)
        assert sum_of_squares([a], rows) == compiled[2](np.array([a]), np.array(rows))
        assert sum_of_squares([a], rows) == expected
    assert math.copysign(1.0, compiled[0](np.array([-0.0]), np.array([1.0]))) == 1.0


@pytest.mark.parametrize('wall', list(WALLS.values()), ids=list(WALLS))
@pytest.mark.parametrize('substeps', [1, 10, 37])
def test_plant_step_compiled_equals_python(jit, wall, substeps):
    """Random torques (the arm thrown into the wall and away): every state equal, bit for bit."""
    config = PlantConfig(wall=wall, substeps=substeps, arm=TwoLinkParameters(gravity=9.81),
                         friction=JointFriction(viscous=(0.7, 0.4), coulomb=(1.5, 0.8)))
    plant, compiled = Plant(config), jit(rk4_step)
    state, h = plant.state, config.period / substeps
    rng = random.Random(substeps)
    in_contact = 0
    for _ in range(1500):
        tau = (rng.uniform(-40.0, 40.0), rng.uniform(-40.0, 40.0))
        plant.step(tau)
        state = compiled(plant.model, h, substeps, *state, *tau)
        assert state == plant.state
        in_contact += plant.true_contact_force()[0] > 0.0
    assert in_contact > 10  # the contact branch was exercised


@pytest.mark.parametrize('config', list(NETWORKS.values()), ids=list(NETWORKS))
def test_network_kernels_compiled_equal_python(jit, config):
    """Forward, eq. (25), the normalized step and the norm agree exactly.

    Inputs over 16 decades (sums where rounding order shows), -0.0 included.
    """
    net = NeuralNetwork(config)
    data = type(net.data)(*(np.array(v, dtype=float) for v in net.data))
    step_compiled, nlms_compiled = jit(forward), jit(nlms_steps)
    momentum_compiled, norm_compiled = jit(momentum_step), jit(weight_norm)
    rng = random.Random(config.hidden)
    for step in range(1500):
        u = [rng.uniform(-3.0, 3.0) * 10.0 ** rng.randint(-8, 8) for _ in range(config.inputs)]
        if step % 17 == 0:
            u[0] = -0.0
        step_compiled(data, np.array(u))
        assert net.forward(u) == list(data.phi)
        if step % 2:
            v = [rng.uniform(-5.0, 5.0) for _ in range(config.outputs)]
            net.update(v)
            data.ev[:] = [eta * vj for eta, vj in zip(config.learning_rates, v)]
        else:
            errors = tuple(rng.uniform(-5.0, 5.0) * 10.0 ** rng.randint(-6, 3)
                           for _ in range(config.outputs))
            rates = tuple(rng.uniform(0.0, 1.0) for _ in range(config.outputs))
            net.normalized_update(errors, rates, 1e-3)
            nlms_compiled(data, errors, rates, 1e-3)
        momentum_compiled(data, config.momentum)
        assert norm_compiled(data.w1, data.w2) == net.norm()
    for name in ('w1', 'w2', 'dw1', 'dw2'):
        assert getattr(data, name).tolist() == getattr(net, name)
    assert net.weights() != NeuralNetwork(config).weights()  # it did learn


LATENCY_3 = replace(scenario('compensated'), name='compensated-latency-3', latency=3)


RUNS = {f'{sc.name}-{method}': with_factors(sc, {'compensator.method': method})
        for sc in [scenario(name) for name in SCENARIO_NAMES] + [LATENCY_3]
        if sc.compensator is not None for method in ('repetitive', 'network', 'paper', 'pi')}
RUNS.update({name: scenario(name) for name in SCENARIO_NAMES
             if scenario(name).compensator is None})


@pytest.mark.parametrize('sc', list(RUNS.values()), ids=list(RUNS))
def test_every_preset_fused_equals_python(sc):
    """5 s of every preset (and 3 steps of reference latency) with every built-in law."""
    fused, python = simulate(sc, 5.0, path='fused'), simulate(sc, 5.0, path='python')
    assert (fused.path, python.path) == ('fused', 'python')
    assert_same_run(fused, python)


def suite_sample():
    """Return {label: (scenario, duration)}: every 20th run of the robustness suite, <= 3 s."""
    spec = load_spec(ROOT / 'config' / 'studies' / 'robustness.yaml')
    tasks, _ = unique_simulations(plan_runs(spec))
    return {key: (s, min(duration, 3.0)) for key, (s, duration) in list(tasks.items())[::20]}


def test_a_sample_of_the_suite_fused_equals_python():
    """Every 20th point of the standard suite: the same runs, bit for bit, on both paths."""
    seen = {'trip': 0, 'stop': 0, 'latency': 0, 'noise': 0, 'held': 0}
    methods = set()
    for key, (sc, duration) in suite_sample().items():
        fused, python = simulate(sc, duration, path='fused'), simulate(sc, duration)
        if python.path == 'python':
            python = simulate(sc, duration, path='python')
        assert_same_run(fused, python)
        o = python.outcome
        seen['trip'] += bool(o.divergence_trips)
        seen['stop'] += o.stopped_at is not None
        seen['latency'] += sc.latency > 0
        seen['noise'] += sc.plant.sensor.force_noise_std > 0.0
        seen['held'] += o.references_held > 0
        methods.add(sc.compensator.method if sc.compensator else None)
    assert all(seen.values()), seen  # the sample covers the guard, the stop, latency, noise
    assert methods == {None, 'repetitive', 'network', 'paper', 'pi'}


COMPENSATED = scenario('compensated')
BRANCHES = {
    # the x command rescaled from free space on (the controller's own x loop unstable)
    'rescue': ({'model_kind': 'identity', 'model_inertia_scale': 0.75},
               lambda law: law.rescue and law.x_gain > 1.0),
    # the x gain fitted over the approach (no latency), the memories' kernel as configured
    'x-gain': ({}, lambda law: not law.rescue and law.x_gain != 1.0 and law.lag == 0),
    # latency 2 identified once the memories learn: their kernel widens to 3 x smoothing
    'lag-2': ({'latency': 2}, lambda law: law.lag == 2 and law.kernel_state().misc[
        repetitive.HALF] == 3 * law.config.repetitive.smoothing),
    # latency 3: the widest kernel window the state is sized for
    'lag-3': ({'latency': 3, 'seed': 3}, lambda law: law.lag == 3 and law.kernel_state().misc[
        repetitive.HALF] == 4 * law.config.repetitive.smoothing),
    # the period given, not measured
    'fixed-period': ({'compensator.repetitive.task_period': 2.0},
                     lambda law: law.period == 2.0 and law.identification[1]),
    # the guard trips and relearns (the reset kernel, a smaller gain scale)
    'relearn': ({'model_kind': 'identity', 'model_inertia_scale': 1.5},
                lambda law: law.scale < 1.0),
    # no learning: the outputs of the initial state only
    'frozen': ({'compensator.mode': 'frozen'},
               lambda law: law.memories is not None and law.identification == (False, False, 0)),
}


def law_after(sc, duration):
    """Return the compensator's law after ``duration`` seconds of the objects' closed loop."""
    loop = ClosedLoop(sc)
    for _ in range(int(round(duration / sc.plant.period))):
        loop.step()
    return loop.compensator.law


@pytest.mark.parametrize('factors,check', list(BRANCHES.values()), ids=list(BRANCHES))
def test_each_branch_of_the_repetitive_law_fused_equals_python(factors, check):
    """5 s runs that take each of the repetitive law's branches: both paths, bit for bit."""
    sc = with_factors(COMPENSATED, factors)
    fused, python = simulate(sc, 5.0, path='fused'), simulate(sc, 5.0, path='python')
    assert_same_run(fused, python)
    assert check(law_after(sc, 5.0))  # the run does take the branch


def test_the_repetitive_reset_kernel_gives_the_initial_state():
    """The reset kernel (what the fused loop runs on 'relearn') equals a new law's state."""
    config = COMPENSATED.compensator
    law = repetitive.RepetitiveLaw(config)
    loop = ClosedLoop(COMPENSATED)
    for _ in range(600):  # in contact, identified, memories learning
        m = loop.plant.measure()
        raw, f_d = loop.task.sample(m.t), loop.task.desired_force(m.t)
        law.step(loop.compensator.sample(m, raw, f_d), True)
        loop.step()
    assert law.memories is not None and law.identification[0]
    st = law.kernel_state()
    repetitive.repetitive_reset(law.params, st, 0.5)
    new = repetitive.RepetitiveLaw(config, 0.5).kernel_state()
    assert st._replace(net=None) == new._replace(net=None)
    for name in ('w1', 'w2', 'dw1', 'dw2', 'flags'):  # the rest: work buffers of a forward
        assert getattr(st.net, name) == getattr(new.net, name), name


class _NoKernel(Law):
    """A law without a kernel (as a plug-in): phi = 0."""

    def step(self, sample, learn):
        return (0.0, 0.0)


def test_the_object_path_runs_what_has_no_kernel(monkeypatch):
    """simulate() takes the fused path only when every component has a kernel, and says so."""
    sc = scenario('compensated')
    assert simulate(sc, 0.1).path == 'fused'
    last_good = with_factors(sc, {'compensator.envelope.fallback': 'last_good'})
    assert simulate(last_good, 0.1).path == 'python'
    with pytest.raises(ValueError, match="no fused path for this scenario: the envelope's"):
        simulate(last_good, 0.1, path='fused')
    monkeypatch.setitem(registry.LAWS, sc.compensator.method, _NoKernel)
    assert simulate(sc, 0.1).path == 'python'
    with pytest.raises(ValueError, match=f"the law '{sc.compensator.method}' has no kernel"):
        simulate(sc, 0.1, path='fused')
    with pytest.raises(ValueError, match='path must be one of'):
        simulate(sc, 0.1, path='c')
