"""Two-layer feed-forward network trained online by back-propagation (eqs. 23-26).

Its learned state is the weight object of format ``nnref-weights-1``::

    {"format": "nnref-weights-1", "inputs": n, "hidden": h, "outputs": m,
     "w1": h rows of n + 1 numbers, "w2": m rows of h + 1 numbers}

W1 and W2 as ``NeuralNetwork`` holds them (the last column multiplies the bias input 1):
``NeuralNetwork.state`` and ``load_state`` (strict: shape, numbers, finite).
"""

from collections import namedtuple
from dataclasses import dataclass
import math
import random

from nnref.core.kernel import column_dot, dot, kernel, sum_of_squares
from nnref.core.laws.base import check_format, numbers
from nnref.core.schema import check, param

WEIGHTS_FORMAT = 'nnref-weights-1'
WEIGHTS_KEYS = ('format', 'inputs', 'hidden', 'outputs', 'w1', 'w2')


NetworkData = namedtuple('NetworkData', 'w1 w2 dw1 dw2 ub hb phi delta back ev flags')
"""Everything a network changes, for its kernels: W1, W2, their last steps (momentum), the
last forward pass's [u; 1] and [h; 1], its outputs, work buffers (back-propagated signal,
NLMS terms, per-output steps) and flags [has_forward]; lists (lists of rows) in the object
path, float64 arrays in the fused path."""


@kernel
def weight_norm(w1, w2):
    """Return the Frobenius norm of all weights (inf/nan when one is not finite).

    As ``math.sqrt(sum(sum(map(mul, row, row)) for row in chain(w1, w2)))``, bit for bit.
    """
    return math.sqrt(sum_of_squares(w1, w2))


@kernel
def forward(net, u):
    """Compute phi = W2 [f(W1 [u; 1]); 1] (eqs. 23, 26) into ``net.phi``; keep the activations."""
    n_in, n_hidden = len(net.ub) - 1, len(net.hb) - 1
    for k in range(n_in):
        net.ub[k] = u[k]
    net.ub[n_in] = 1.0
    for i in range(n_hidden):
        net.hb[i] = math.tanh(0.5 * dot(net.w1[i], net.ub))  # f of eq. (26)
    net.hb[n_hidden] = 1.0
    for j in range(len(net.phi)):
        net.phi[j] = dot(net.w2[j], net.hb)
    net.flags[0] = 1.0


@kernel
def nlms_steps(net, errors, rates, eps):
    """Put the per-output steps of ``NeuralNetwork.normalized_update`` into ``net.ev``."""
    ub, hb, back = net.ub, net.hb, net.back
    n_hidden = len(hb) - 1
    uu, hh = dot(ub, ub), dot(hb, hb)
    for j in range(len(net.ev)):
        row = net.w2[j]
        for i in range(n_hidden):
            back[i] = row[i] * (0.5 * (1.0 - hb[i] * hb[i]))  # d phi_j / d h_i times f'(a_i)
        net.ev[j] = rates[j] * errors[j] / (eps + hh + uu * dot(back, back))


@kernel
def momentum_step(net, alpha):
    """Apply Delta w = ev_j d phi_j / d w + alpha Delta w(t - 1) at the last forward pass."""
    w1, w2, dw1, dw2, ub, hb, ev, delta = (net.w1, net.w2, net.dw1, net.dw2, net.ub, net.hb,
                                           net.ev, net.delta)
    n_out, n_hidden, n_input = len(ev), len(hb), len(ub)
    # Back-propagated signal at each hidden unit, with the pre-update output weights: column
    # i of W2 dotted with ev (the bias column, last, is not back-propagated).
    for i in range(n_hidden - 1):
        delta[i] = 0.5 * (1.0 - hb[i] * hb[i]) * column_dot(ev, w2, i)
    for j in range(n_out):
        e, row, drow = ev[j], w2[j], dw2[j]
        for i in range(n_hidden):
            d = e * hb[i] + alpha * drow[i]
            drow[i] = d
            row[i] += d
    for i in range(n_hidden - 1):
        di, row, drow = delta[i], w1[i], dw1[i]
        for k in range(n_input):
            d = di * ub[k] + alpha * drow[k]
            drow[k] = d
            row[k] += d


def bipolar_sigmoid(x):
    """Return f(x) = (1 - exp(-x)) / (1 + exp(-x)) (eq. 26), which equals tanh(x / 2)."""
    return math.tanh(0.5 * x)


@dataclass(frozen=True)
class NetworkConfig:
    """Shape and learning constants of the network.

    inputs: number of inputs (a constant bias input is added internally to both layers).
    hidden: hidden units, paper: 6.
    outputs: linear outputs, here 2: phi = [phi_p, phi_f].
    learning_rates: eta per output of eq. (25) (the paper 'optimizes' eta; one per output).
    momentum: alpha of eq. (25), paper: 0.9.
    init_scale: initial weights are uniform in [-init_scale, init_scale] ('small values').
    seed: seed of the weight initialization.
    """

    hidden: int = param(6, 'hidden units (paper: 6)', low=1, high=256)
    learning_rates: tuple = param((1e-3, 3e-4), 'eta per output [phi_p, phi_f] (eq. 25)',
                                  low=0.0, high=1e9, length=None)
    momentum: float = param(0.9, 'alpha of eq. (25)', low=0.0, high=1.0, open_high=True)
    init_scale: float = param(0.03, 'initial weights uniform in [-s, s]', low=0.0, high=100.0)
    seed: int = param(1, 'seed of the initial weights', low=0, high=2**31 - 1)
    inputs: int = 6
    outputs: int = 2

    def __post_init__(self):
        """Validate the shape and learning constants (the shape is not a parameter).

        ``inputs`` and ``outputs`` follow from what the network is used for (the compensator
        sets them per method), so they are plain fields, not configuration parameters.
        """
        check(self)
        for name in ('inputs', 'outputs'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 256:
                raise ValueError(f'NetworkConfig.{name} must be an integer in [1, 256]: {value!r}')
        if len(self.learning_rates) != self.outputs:
            raise ValueError(f'NetworkConfig.learning_rates needs {self.outputs} values (one per '
                             f'output), got {len(self.learning_rates)}')


@kernel
def restart(net, w1, w2):
    """Put the weights back to (w1, w2), with no momentum memory and no forward pass."""
    for i in range(len(net.w1)):
        for k in range(len(net.w1[i])):
            net.w1[i][k], net.dw1[i][k] = w1[i][k], 0.0
    for j in range(len(net.w2)):
        for i in range(len(net.w2[j])):
            net.w2[j][i], net.dw2[j][i] = w2[j][i], 0.0
    net.flags[0] = 0.0


@kernel
def network_health(p, st):
    """Return the Frobenius norm of the weights of a law whose state holds its network ``net``.

    The ``health`` kernel of the laws with a network (``laws.base.LawKernel``).
    """
    return weight_norm(st.net.w1, st.net.w2)


class NeuralNetwork:
    """phi = W2 [f(W1 [u; 1]); 1] with f of eq. (26), linear outputs.

    Weights are plain nested lists: W1 is hidden x (inputs + 1), W2 outputs x (hidden + 1),
    the last column multiplying the bias input 1. ``data`` (``NetworkData``) holds them with
    everything else the kernels ``forward``, ``nlms_steps`` and ``momentum_step`` change; the
    methods run those kernels as plain Python (the fused closed loop compiles the same ones).
    """

    def __init__(self, config=NetworkConfig()):
        """Draw small seeded random initial weights."""
        self.config = config
        rng = random.Random(config.seed)
        s = config.init_scale
        w1 = [[rng.uniform(-s, s) for _ in range(config.inputs + 1)]
              for _ in range(config.hidden)]
        w2 = [[rng.uniform(-s, s) for _ in range(config.hidden + 1)]
              for _ in range(config.outputs)]
        self._set(w1, w2)

    @property
    def w1(self):
        """W1, hidden rows of inputs + 1 floats."""
        return self.data.w1

    @property
    def w2(self):
        """W2, outputs rows of hidden + 1 floats."""
        return self.data.w2

    @property
    def dw1(self):
        """The last step of W1 (momentum memory)."""
        return self.data.dw1

    @property
    def dw2(self):
        """The last step of W2 (momentum memory)."""
        return self.data.dw2

    def _set(self, w1, w2):
        c = self.config
        self.data = NetworkData(
            w1, w2, [[0.0] * (c.inputs + 1) for _ in range(c.hidden)],
            [[0.0] * (c.hidden + 1) for _ in range(c.outputs)], [0.0] * (c.inputs + 1),
            [0.0] * (c.hidden + 1), [0.0] * c.outputs, [0.0] * c.hidden, [0.0] * c.hidden,
            [0.0] * c.outputs, [0.0])

    def forward(self, u):
        """Return phi for input vector u and remember the activations for ``update``."""
        if len(u) != self.config.inputs:
            raise ValueError(f'the network takes {self.config.inputs} inputs, not {len(u)}')
        forward(self.data, u)
        return list(self.data.phi)

    def update(self, v):
        """Apply one step of eq. (25) with training signal v at the last forward input.

        Delta w(t) = eta [d phi / d w]^T v + alpha Delta w(t - 1), w += Delta w, i.e. gradient
        descent on the objective J = v^T v / 2 of eq. (23) with dv/dw = -d phi/dw (eq. 24).
        d phi_j / d W2[j][i] = h_i and d phi_j / d W1[i][k] = W2[j][i] f'(a_i) u_k, with
        f'(a) = (1 - f(a)^2) / 2. Gradients use the weights that produced the last output.
        """
        self._need_forward()
        ev = self.data.ev
        for j, (eta, vj) in enumerate(zip(self.config.learning_rates, v)):
            ev[j] = eta * vj
        momentum_step(self.data, self.config.momentum)

    def normalized_update(self, errors, rates, eps):
        """Move each output j at the last input by about rates[j] * errors[j] (normalized LMS).

        The step of output j is rates[j] * errors[j] * (d phi_j / d w) / (eps + |d phi_j/dw|^2),
        so that its own first-order change at the last input is rates[j] / (1 + eps / |.|^2)
        of errors[j], whatever the size of the activations (beyond the paper: eq. 25 with the
        learning rate normalized by the gradient norm). The steps of all outputs are summed and
        applied as one eq. (25) step (momentum ``config.momentum``).
        """
        self._need_forward()
        nlms_steps(self.data, errors, rates, eps)
        momentum_step(self.data, self.config.momentum)

    def norm(self):
        """Return the Frobenius norm of all weights (``weight_norm``)."""
        return weight_norm(self.w1, self.w2)

    def has_forward(self):
        """Return True once a forward pass was made since creation or ``set_weights``."""
        return self.data.flags[0] != 0.0

    def _need_forward(self):
        if not self.has_forward():
            raise RuntimeError('update() needs a forward() first')

    def output_gradient(self, u):
        """Return d phi / d w at input u as (dW1, dW2) per output, for tests and analysis.

        dW1[j][i][k] = d phi_j / d W1[i][k], dW2[j][i] = d phi_j / d W2[j][i] (zero for other
        rows of W2).
        """
        ub = list(u) + [1.0]
        hb = [bipolar_sigmoid(sum(w * x for w, x in zip(row, ub))) for row in self.w1] + [1.0]
        d_w1 = [[[self.w2[j][i] * 0.5 * (1.0 - hb[i] * hb[i]) * x for x in ub]
                 for i in range(self.config.hidden)] for j in range(self.config.outputs)]
        d_w2 = [list(hb) for _ in range(self.config.outputs)]
        return d_w1, d_w2

    def weights(self):
        """Return a deep copy of (W1, W2)."""
        return [r[:] for r in self.w1], [r[:] for r in self.w2]

    def state(self):
        """Return the weights as an object of format ``nnref-weights-1`` (module doc)."""
        c = self.config
        w1, w2 = self.weights()
        return {'format': WEIGHTS_FORMAT, 'inputs': c.inputs, 'hidden': c.hidden,
                'outputs': c.outputs, 'w1': w1, 'w2': w2}

    def load_state(self, state):
        """Take weights of format ``nnref-weights-1`` of this network's shape.

        Raises ValueError (one line) for anything else; the weights then stay as they were.
        """
        check_format(state, WEIGHTS_FORMAT, WEIGHTS_KEYS)
        c = self.config
        shape = (c.inputs, c.hidden, c.outputs)
        found = tuple(state[key] for key in ('inputs', 'hidden', 'outputs'))
        if any(type(n) is not int for n in found) or found != shape:
            raise ValueError(f'are for a {"-".join(str(n)[:20] for n in found)} network, '
                             f'not the {"-".join(map(str, shape))} network of this law')
        w1 = numbers(state['w1'], (c.hidden, c.inputs + 1), 'w1')
        w2 = numbers(state['w2'], (c.outputs, c.hidden + 1), 'w2')
        self.set_weights(w1, w2)

    def set_weights(self, w1, w2):
        """Replace the weights (shape-checked) and clear the momentum memory."""
        c = self.config
        if (len(w1) != c.hidden or any(len(r) != c.inputs + 1 for r in w1)
                or len(w2) != c.outputs or any(len(r) != c.hidden + 1 for r in w2)):
            raise ValueError('weight shapes do not match the network configuration')
        self._set([[float(x) for x in r] for r in w1], [[float(x) for x in r] for r in w2])
