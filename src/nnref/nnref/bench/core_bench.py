"""ROS-free benchmarks: closed loop, network and plant; C kernel, scalar Python and numpy.

No rclpy here. ``python -m nnref.bench.core_bench --duration 5 --repeats 5 --output core.json``
times

- core: ``simulate(scenario('compensated'))`` (plant with its RK4 sub-steps, task, compensator
  with forward + update, supervisor and controller), µs per 5 ms control step, with the plant's
  compiled kernel (the default) and with its Python reference kernel;
- network: forward + normalized update of the compensator network (nnref's law), replaying
  the sequence the compensated closed loop feeds it: compiled kernel (``NeuralNetwork``,
  kernel 'c'), scalar Python (kernel 'python') and numpy (``NumpyNetwork``);
- plant: one control step (10 RK4 sub-steps): compiled kernel (``Plant``, kernel 'c'), scalar
  Python (kernel 'python') and numpy (``numpy_plant``).

Every figure is the median over ``repeats`` runs (the spread is reported too).
"""

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np

from nnref.core.network import NeuralNetwork
from nnref.core.plant import Plant
from nnref.core.scenarios import scenario
from nnref.core.simulation import ClosedLoop, simulate


def summary(samples):
    """Return {'median', 'min', 'max', 'n'} of a list of timings."""
    return {'median': statistics.median(samples), 'min': min(samples), 'max': max(samples),
            'n': len(samples)}


def time_core(duration=5.0, repeats=5, kernels=('c', 'python')):
    """Return {kernel: [µs per control step, ...]} of the compensated closed loop."""
    sc = scenario('compensated')
    steps = int(round(duration / sc.plant.period))
    out = {kernel: [] for kernel in kernels}
    for kernel in kernels:  # warm-up (first calls, caches), not timed
        simulate(sc, min(duration, 0.25), plant_kernel=kernel)
    for _ in range(repeats):  # interleaved, so that both see the same machine load
        for kernel in kernels:
            start = time.perf_counter()
            simulate(sc, duration, plant_kernel=kernel)
            out[kernel].append((time.perf_counter() - start) / steps * 1e6)
    return out


def network_trace(duration=5.0):
    """Return (calls, config, initial weights) of a compensated run's network.

    calls: [('f', u) | ('u', (errors, rates, eps)), ...] in the order the loop made them.
    """
    loop = ClosedLoop(scenario('compensated'))
    net = loop.compensator.network
    initial = net.weights()
    calls = []
    forward, update = net.forward, net.normalized_update

    def traced_forward(u):
        calls.append(('f', tuple(u)))
        return forward(u)

    def traced_update(errors, rates, eps):
        calls.append(('u', (tuple(errors), tuple(rates), eps)))
        return update(errors, rates, eps)

    net.forward, net.normalized_update = traced_forward, traced_update
    for _ in range(int(round(duration / loop.plant.config.period))):
        loop.step()
    return calls, net.config, initial


class NumpyNetwork:
    """The network of ``nnref.core.network`` with numpy arrays (for comparison only)."""

    def __init__(self, config, weights):
        """Start from the given weights (w1, w2)."""
        self.w1, self.w2 = np.array(weights[0]), np.array(weights[1])
        self.dw1, self.dw2 = np.zeros_like(self.w1), np.zeros_like(self.w2)
        self.alpha = config.momentum
        self._ub = np.ones(config.inputs + 1)
        self._hb = np.ones(config.hidden + 1)

    def forward(self, u):
        """Return phi = W2 [tanh(W1 [u; 1] / 2); 1]."""
        self._ub[:-1] = u
        self._hb[:-1] = np.tanh(0.5 * (self.w1 @ self._ub))
        return self.w2 @ self._hb

    def normalized_update(self, errors, rates, eps):
        """Apply the normalized step of ``NeuralNetwork.normalized_update``."""
        slopes = 0.5 * (1.0 - self._hb[:-1] ** 2)
        gains = ((self.w2[:, :-1] * slopes) ** 2).sum(axis=1)
        denominator = eps + self._hb @ self._hb + (self._ub @ self._ub) * gains
        self._apply(np.asarray(rates) * np.asarray(errors) / denominator)

    def _apply(self, ev):
        """Momentum back-propagation step of eq. (25) with the steps ev."""
        h = self._hb[:-1]
        delta = 0.5 * (1.0 - h * h) * (ev @ self.w2[:, :-1])
        self.dw2 = np.outer(ev, self._hb) + self.alpha * self.dw2
        self.w2 += self.dw2
        self.dw1 = np.outer(delta, self._ub) + self.alpha * self.dw1
        self.w1 += self.dw1


def replay(net, calls):
    """Replay a network trace on ``net``; return (seconds, last output)."""
    out = None
    forward, update = net.forward, net.normalized_update
    start = time.perf_counter()
    for kind, arg in calls:
        if kind == 'f':
            out = forward(arg)
        else:
            update(*arg)
    return time.perf_counter() - start, out


def time_network(duration=5.0, repeats=5):
    """Return {'c', 'python', 'numpy': [...]} µs per forward + update, and the deviations."""
    calls, config, initial = network_trace(duration)
    pairs = sum(1 for kind, _ in calls if kind == 'f')

    def scalar(kernel):
        net = NeuralNetwork(config, kernel=kernel)
        net.set_weights(*initial)
        return net

    makers = {'c': lambda: scalar('c'), 'python': lambda: scalar('python'),
              'numpy': lambda: NumpyNetwork(config, initial)}
    result = {name: [] for name in makers}
    for _ in range(repeats):  # interleaved, so that all see the same machine load
        for name, make in makers.items():
            seconds, _ = replay(make(), calls)
            result[name].append(seconds / pairs * 1e6)
    outputs = {name: replay(make(), calls)[1] for name, make in makers.items()}
    result['numpy_max_deviation'] = float(np.max(np.abs(np.array(outputs['python'])
                                                        - outputs['numpy'])))
    result['c_equals_python'] = outputs['c'] == outputs['python']
    return result


def numpy_plant(config):
    """Return step(state, tau) -> state: the plant's RK4 with numpy vectors and a 2x2 solve."""
    arm = Plant(config).arm
    friction, wall = config.friction, config.wall
    viscous, coulomb = np.array(friction.viscous), np.array(friction.coulomb)
    h = config.period / config.substeps

    def derivative(s, tau):
        q1, q2, qd1, qd2 = s
        d11, d12, d22 = arm.inertia_terms(q2)
        bias = np.array(arm.bias_terms(q1, q2, qd1, qd2))
        qd = s[2:]
        tau_f = viscous * qd + coulomb * np.tanh(qd / friction.velocity_scale)
        x, y, j11, j12, j21, j22 = arm.kinematics(q1, q2)
        jac = np.array([[j11, j12], [j21, j22]])
        tau_e = jac.T @ np.array(wall.contact_force(x, y))
        qdd = np.linalg.solve(np.array([[d11, d12], [d12, d22]]), tau - bias - tau_f - tau_e)
        return np.concatenate((qd, qdd))

    def step(state, tau):
        s = np.asarray(state, dtype=float)
        tau = np.asarray(tau, dtype=float)
        for _ in range(config.substeps):
            k1 = derivative(s, tau)
            k2 = derivative(s + 0.5 * h * k1, tau)
            k3 = derivative(s + 0.5 * h * k2, tau)
            k4 = derivative(s + h * k3, tau)
            s = s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return s

    return step


def time_plant(steps=500, repeats=5):
    """Return {'c': [...], 'python': [...], 'numpy': [...]} µs per control step, deviations."""
    config = scenario('compensated').plant
    taus = [(20.0 * math.sin(0.01 * k), 5.0 * math.cos(0.013 * k)) for k in range(steps)]
    result = {'c': [], 'python': [], 'numpy': []}
    for _ in range(repeats):
        plants = {}
        for kernel in ('c', 'python'):
            plant = plants[kernel] = Plant(config, kernel=kernel)
            start = time.perf_counter()
            for tau in taus:
                plant.step(tau)
            result[kernel].append((time.perf_counter() - start) / steps * 1e6)
        step, state = numpy_plant(config), Plant(config).state
        start = time.perf_counter()
        for tau in taus:
            state = step(state, tau)
        result['numpy'].append((time.perf_counter() - start) / steps * 1e6)
    result['numpy_max_deviation'] = float(np.max(np.abs(np.array(plant.state) - state)))
    result['c_equals_python'] = plants['c'].state == plants['python'].state
    return result


def run(duration=5.0, repeats=5, plant_steps=500):
    """Run all core benchmarks; return a JSON-able dict of summaries."""
    core = time_core(duration, repeats)
    network = time_network(duration, repeats)
    plant = time_plant(plant_steps, repeats)
    return {
        'duration': duration, 'repeats': repeats,
        'core_us': summary(core['c']), 'core_python_plant_us': summary(core['python']),
        'nn_us': summary(network['c']), 'nn_python_us': summary(network['python']),
        'nn_numpy_us': summary(network['numpy']), 'nn_c_equals_python': network['c_equals_python'],
        'nn_numpy_max_deviation': network['numpy_max_deviation'],
        'plant_us': summary(plant['c']), 'plant_python_us': summary(plant['python']),
        'plant_numpy_us': summary(plant['numpy']),
        'plant_c_equals_python': plant['c_equals_python'],
        'plant_numpy_max_deviation': plant['numpy_max_deviation'],
    }


def emit_json(result, output=None):
    """Print ``result`` as JSON and also write it to the file ``output`` when given."""
    text = json.dumps(result, indent=1)
    if output:
        with open(output, 'w', encoding='utf-8') as f:
            f.write(text + '\n')
    print(text)


def main(args=None):
    """Command line: time the core and write/print the summaries as JSON."""
    parser = argparse.ArgumentParser(prog='python -m nnref.bench.core_bench',
                                     description='ROS-free core benchmarks of nnref.')
    parser.add_argument('--duration', type=float, default=5.0, help='sim time per run [s]')
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--plant-steps', type=int, default=500)
    parser.add_argument('--output', help='JSON file to write (default: stdout only)')
    ns = parser.parse_args(args)
    if not ns.duration > 0.0 or ns.repeats < 1 or ns.plant_steps < 1:
        parser.error('--duration must be > 0, --repeats and --plant-steps >= 1')
    result = run(ns.duration, ns.repeats, ns.plant_steps)
    emit_json(result, ns.output)
    return 0


if __name__ == '__main__':
    sys.exit(main())
