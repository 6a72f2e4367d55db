"""The compiled network kernel (_network.c) against its Python reference: bit for bit equal."""

import random

import pytest

from nnref.core import network as network_module
from nnref.core.network import NetworkConfig, NeuralNetwork, weight_norm
from nnref.core.scenarios import scenario, with_factors
from nnref.core.simulation import ClosedLoop

CONFIGS = {
    'paper': NetworkConfig(),
    'other-shape': NetworkConfig(inputs=3, hidden=11, outputs=4,
                                 learning_rates=(0.1, 0.2, 0.05, 0.3)),
    'large-weights': NetworkConfig(init_scale=2.0, seed=9),
}


def test_the_installed_package_has_the_compiled_kernel():
    """The build compiles _network.c; a silent fallback to Python would only be slower."""
    assert network_module._network is not None
    assert NeuralNetwork().kernel == 'c'
    assert NeuralNetwork(kernel='python').kernel == 'python'
    with pytest.raises(ValueError, match='kernel must be one of'):
        NeuralNetwork(kernel='gpu')


@pytest.mark.parametrize('config', list(CONFIGS.values()), ids=list(CONFIGS))
def test_random_training_gives_identical_weights(config):
    """Inputs over 16 decades (sums where rounding order shows), -0.0 included."""
    c, py = NeuralNetwork(config, kernel='c'), NeuralNetwork(config, kernel='python')
    rng = random.Random(config.hidden)
    for step in range(2000):
        u = [rng.uniform(-3.0, 3.0) * 10.0 ** rng.randint(-8, 8) for _ in range(config.inputs)]
        if step % 17 == 0:
            u[0] = -0.0
        assert c.forward(u) == py.forward(u)
        v = [rng.uniform(-5.0, 5.0) for _ in range(config.outputs)]
        c.update(v)
        py.update(v)
    assert (c.w1, c.w2, c.dw1, c.dw2) == (py.w1, py.w2, py.dw1, py.dw2)
    assert c.weights() != NeuralNetwork(config).weights()  # it did learn


@pytest.mark.parametrize('config', list(CONFIGS.values()), ids=list(CONFIGS))
def test_normalized_training_and_norm_give_identical_results(config):
    """normalized_update (NLMS) and norm(): the compiled and the Python kernel agree exactly."""
    c, py = NeuralNetwork(config, kernel='c'), NeuralNetwork(config, kernel='python')
    rng = random.Random(config.hidden + 1)
    for step in range(2000):
        u = [rng.uniform(-3.0, 3.0) * 10.0 ** rng.randint(-8, 8) for _ in range(config.inputs)]
        if step % 13 == 0:
            u[-1] = -0.0
        assert c.forward(u) == py.forward(u)
        errors = [rng.uniform(-5.0, 5.0) * 10.0 ** rng.randint(-6, 3)
                  for _ in range(config.outputs)]
        rates = [rng.uniform(0.0, 1.0) for _ in range(config.outputs)]
        c.normalized_update(errors, rates, 1e-3)
        py.normalized_update(errors, rates, 1e-3)
        assert c.norm() == py.norm() == weight_norm(py.w1, py.w2)
    assert (c.w1, c.w2, c.dw1, c.dw2) == (py.w1, py.w2, py.dw1, py.dw2)
    assert c.weights() != NeuralNetwork(config).weights()


@pytest.mark.parametrize('method', ['network', 'paper'])
def test_compensated_closed_loop_learns_identically(method):
    """Two seconds of the compensated scenario: the same weights with either kernel."""
    preset = with_factors(scenario('compensated'), {'compensator.method': method})
    loops = [ClosedLoop(preset) for _ in range(2)]
    loops[1].compensator.network.kernel = 'python'
    for _ in range(400):
        taus = [loop.step()[4] for loop in loops]
        assert taus[0] == taus[1]
    nets = [loop.compensator.network for loop in loops]
    assert nets[0].kernel == 'c' and nets[1].kernel == 'python'
    assert nets[0].weights() == nets[1].weights()


def test_kernel_rejects_malformed_weights():
    """Shapes are checked in C too: a ragged or short matrix is an error, not a crash."""
    net = NeuralNetwork()
    u = [0.1] * net.config.inputs
    with pytest.raises(ValueError, match='w1'):
        network_module._network.forward(net.w1[:-1] + [[0.0]], net.w2, u)
    with pytest.raises(ValueError, match='w2'):
        network_module._network.forward(net.w1, [[0.0]], u)
    with pytest.raises(TypeError):
        network_module._network.forward(net.w1, net.w2, [None] * net.config.inputs)
    phi, ub, hb = network_module._network.forward(net.w1, net.w2, u)
    with pytest.raises(ValueError):
        network_module._network.update(net.w1, net.w2, net.dw1, net.dw2, ub[:-1], hb,
                                       [0.0, 0.0], 0.9)
    with pytest.raises(ValueError, match='w2'):
        network_module._network.nlms_ev([[0.0]], ub, hb, [1.0, 1.0], [0.1, 0.1], 1e-3)
    with pytest.raises(TypeError):
        network_module._network.nlms_ev(net.w2, ub, hb, [None, 1.0], [0.1, 0.1], 1e-3)
    with pytest.raises(ValueError):
        network_module._network.norm(net.w1, [[]])
