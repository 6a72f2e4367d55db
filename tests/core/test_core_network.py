"""The two-layer network: eq. (26) activation, d phi / d w and the momentum update eq. (25)."""

import copy
import math

import numpy as np
import pytest

from nnref.core.network import bipolar_sigmoid, NetworkConfig, NeuralNetwork

U1 = (0.3, -1.2, 0.8, 0.05, -0.6, 1.4)
U2 = (-0.7, 0.4, -0.2, 1.1, 0.9, -0.3)


def flat(w1, w2):
    """Return (W1, W2) as one flat numpy vector."""
    return np.concatenate([np.ravel(w1), np.ravel(w2)])


def gradient_matrix(net, u):
    """Return d phi / d w as an (outputs, n_weights) matrix, from ``output_gradient``."""
    d_w1, d_w2 = net.output_gradient(u)
    c = net.config
    rows = []
    for j in range(c.outputs):
        g2 = np.zeros((c.outputs, c.hidden + 1))
        g2[j] = d_w2[j]
        rows.append(flat(d_w1[j], g2))
    return np.array(rows)


def test_bipolar_sigmoid_is_eq26():
    """f(x) = (1 - exp(-x)) / (1 + exp(-x)) over a wide range, odd, bounded by 1."""
    for x in np.linspace(-30.0, 30.0, 601):
        expected = (1.0 - math.exp(-x)) / (1.0 + math.exp(-x))
        assert bipolar_sigmoid(x) == pytest.approx(expected, rel=1e-12, abs=1e-15)
        assert bipolar_sigmoid(-x) == -bipolar_sigmoid(x)
    assert bipolar_sigmoid(0.0) == 0.0
    assert bipolar_sigmoid(800.0) == 1.0 and bipolar_sigmoid(-800.0) == -1.0


def test_forward_is_two_layer_with_bias_and_linear_outputs():
    """The output phi = W2 [f(W1 [u; 1]); 1] computed independently with numpy."""
    net = NeuralNetwork(NetworkConfig(init_scale=0.8, seed=5))
    w1, w2 = (np.array(w) for w in net.weights())
    hidden = np.tanh(0.5 * (w1 @ np.append(U1, 1.0)))
    expected = w2 @ np.append(hidden, 1.0)
    assert np.allclose(net.forward(U1), expected, rtol=1e-13, atol=1e-15)
    assert w1.shape == (6, 7) and w2.shape == (2, 7)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_output_gradient_matches_finite_differences(seed):
    """Every entry of d phi / d w (both layers, both outputs) equals a central difference."""
    net = NeuralNetwork(NetworkConfig(init_scale=0.7, seed=seed))
    analytic = gradient_matrix(net, U1)
    w1, w2 = net.weights()
    h = 1e-6
    numeric = np.zeros_like(analytic)
    col = 0
    for layer in (w1, w2):
        for r, row in enumerate(layer):
            for c in range(len(row)):
                saved = row[c]
                probe = NeuralNetwork(net.config)
                row[c] = saved + h
                probe.set_weights(w1, w2)
                plus = np.array(probe.forward(U1))
                row[c] = saved - h
                probe.set_weights(w1, w2)
                minus = np.array(probe.forward(U1))
                row[c] = saved
                numeric[:, col] = (plus - minus) / (2.0 * h)
                col += 1
    assert col == analytic.shape[1] == 6 * 7 + 2 * 7
    assert np.abs(analytic - numeric).max() < 1e-8
    assert np.abs(analytic).max() > 0.1


def test_momentum_update_is_eq25_exactly():
    """After two updates, Delta w = eta [d phi / d w]^T v + alpha Delta w(t - 1) (eq. 25).

    eta is per output (diag(eta) v); d phi / d w is evaluated with the weights that produced
    the output being trained, i.e. before the update.
    """
    config = NetworkConfig(learning_rates=(0.05, 0.02), momentum=0.9, init_scale=0.6, seed=7)
    net = NeuralNetwork(config)
    eta, alpha = np.array(config.learning_rates), config.momentum
    w_prev = flat(*net.weights())
    delta_prev = np.zeros_like(w_prev)
    for u, v in ((U1, (0.8, -1.5)), (U2, (-0.4, 2.5))):
        net.forward(u)
        grad = gradient_matrix(net, u)
        expected_delta = grad.T @ (eta * np.array(v)) + alpha * delta_prev
        net.update(v)
        w_now = flat(*net.weights())
        assert np.allclose(w_now - w_prev, expected_delta, rtol=1e-12, atol=1e-15)
        assert np.allclose(flat(net.dw1, net.dw2), expected_delta, rtol=1e-12, atol=1e-15)
        w_prev, delta_prev = w_now, expected_delta
    assert np.abs(delta_prev).max() > 1e-3


def test_update_descends_the_objective_eq23():
    """With v = target - phi (dv/dw = -dphi/dw, eq. 24), updates reduce J = v^T v / 2."""
    net = NeuralNetwork(NetworkConfig(learning_rates=(0.05, 0.05), momentum=0.0))
    target = np.array([0.3, -0.2])
    objective = []
    for _ in range(50):
        v = target - np.array(net.forward(U1))
        objective.append(0.5 * v @ v)
        net.update(tuple(v))
    assert objective[-1] < 1e-2 * objective[0]
    assert all(b <= a for a, b in zip(objective, objective[1:]))


def test_update_needs_forward_and_zero_rate_freezes_output():
    """update() before forward() raises; eta = 0 for an output leaves its row unchanged."""
    net = NeuralNetwork()
    with pytest.raises(RuntimeError):
        net.update((1.0, 1.0))
    net = NeuralNetwork(NetworkConfig(learning_rates=(0.0, 0.1)))
    w2_before = copy.deepcopy(net.w2)
    net.forward(U1)
    net.update((5.0, 0.0))
    assert net.w2 == w2_before


def test_initial_weights_small_seeded_and_set_weights_checks_shape():
    """Weights lie in [-init_scale, init_scale], repeat per seed, differ across seeds."""
    a, b = NeuralNetwork(NetworkConfig(seed=3)), NeuralNetwork(NetworkConfig(seed=3))
    assert a.weights() == b.weights()
    assert a.weights() != NeuralNetwork(NetworkConfig(seed=4)).weights()
    scale = a.config.init_scale
    assert np.abs(flat(*a.weights())).max() <= scale
    w1, w2 = a.weights()
    with pytest.raises(ValueError):
        a.set_weights(w1[:-1], w2)
    with pytest.raises(ValueError):
        a.set_weights(w1, [row[:-1] for row in w2])
