"""ROS-free benchmarks: the closed loop on its two paths, the network and the plant kernels.

No rclpy here. ``python -m nnref.bench.core_bench --duration 5 --repeats 5 --output core.json``
times

- core: ``simulate(scenario, duration, path=...)`` µs per 5 ms control step, the fused path
  (the closed loop compiled by numba, ``nnref.core.fused``) and the python path (the objects,
  as the ROS nodes run them), interleaved, on 'compensated' and on 'uncertain' (the same cell
  without compensator); every result of the two paths compared bit for bit;
- compile: the first fused run of 'compensated' in a fresh process with an empty numba cache
  (imports and compilation), then in another fresh process with that cache (``--compile``);
- network: forward + normalized update of nnref's law's network (7-6-3) on a seeded sequence
  of inputs: its kernels compiled (in a compiled loop) and as plain Python (``NeuralNetwork``);
- plant: one control step (10 RK4 sub-steps): ``rk4_step`` compiled (in a compiled loop) and
  ``Plant.step`` in plain Python; the same states, bit for bit.

Every figure is the median over ``repeats`` runs (the spread is reported too).
"""

import argparse
import json
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from nnref.core.network import NetworkConfig, NeuralNetwork
from nnref.core.plant import Plant
from nnref.core.scenarios import scenario
from nnref.core.simulation import SERIES, simulate

SCENARIOS = {'compensated': 'compensated', 'uncompensated': 'uncertain'}
"""The bench's names of the two timed scenarios -> their preset."""
COMPILE = ('import time; t = time.perf_counter(); '
           'from nnref.core.scenarios import scenario; '
           'from nnref.core.simulation import simulate; '
           "r = simulate(scenario('compensated'), 0.01, path='fused'); "
           'print(time.perf_counter() - t)')


def summary(samples):
    """Return {'median', 'min', 'max', 'n'} of a list of timings."""
    return {'median': statistics.median(samples), 'min': min(samples), 'max': max(samples),
            'n': len(samples)}


def same_result(a, b):
    """Return True if two SimulationResults hold the same series and outcome, bit for bit."""
    return (all(np.array_equal(getattr(a, n), getattr(b, n)) for n in SERIES)
            and a.outcome == b.outcome)


def time_core(duration=5.0, repeats=5):
    """Return {(name, path, clock): [µs per control step, ...]} and {name: paths agree}.

    clock: 'wall' (perf_counter) or 'cpu' (this process's CPU time: on a shared machine the
    wall time also counts the time other processes had the CPU).
    """
    out, same = {}, {}
    for name, preset in SCENARIOS.items():
        sc = scenario(preset)
        steps = int(round(duration / sc.plant.period))
        runs = {}
        for path in ('fused', 'python'):  # warm-up (compilation, first calls), not timed
            simulate(sc, min(duration, 0.25), path=path)
            out[name, path, 'wall'], out[name, path, 'cpu'] = [], []
        for _ in range(repeats):  # interleaved, so that both see the same machine load
            for path in ('fused', 'python'):
                start, cpu = time.perf_counter(), time.process_time()
                runs[path] = simulate(sc, duration, path=path)
                out[name, path, 'wall'].append((time.perf_counter() - start) / steps * 1e6)
                out[name, path, 'cpu'].append((time.process_time() - cpu) / steps * 1e6)
        same[name] = same_result(runs['fused'], runs['python'])
    return out, same


def time_compile():
    """Return (s to the first fused run with an empty cache, s with that cache), fresh each."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        return tuple(float(subprocess.run([sys.executable, '-c', COMPILE], env=env, check=True,
                                          capture_output=True, text=True).stdout)
                     for _ in range(2))


def network_sequence(steps, seed=3):
    """Return (inputs, errors, rates): a seeded sequence of a 7-6-3 network's training."""
    rng = random.Random(seed)
    us = [[rng.uniform(-1.0, 1.0) for _ in range(7)] for _ in range(steps)]
    errors = [tuple(rng.uniform(-0.01, 0.01) for _ in range(3)) for _ in range(steps)]
    return us, errors, (0.1, 0.02, 0.01)


def _compiled_replays():
    """Return (network replay, plant replay) compiled by numba (the kernels registered)."""
    import numba

    from nnref.core import fused  # noqa: F401 - registers the kernels with numba
    from nnref.core.network import forward, momentum_step, nlms_steps
    from nnref.core.plant import rk4_step

    @numba.njit
    def network(data, us, errors, rates):
        for i in range(len(us)):
            forward(data, us[i])
            nlms_steps(data, (errors[i, 0], errors[i, 1], errors[i, 2]), rates, 1e-3)
            momentum_step(data, 0.0)

    @numba.njit
    def plant(model, h, substeps, state, taus):
        q1, q2, w1, w2 = state
        for i in range(len(taus)):
            q1, q2, w1, w2 = rk4_step(model, h, substeps, q1, q2, w1, w2, taus[i, 0],
                                      taus[i, 1])
        return q1, q2, w1, w2

    return network, plant


def time_network(steps=1000, repeats=5):
    """Return {'compiled', 'python': [µs per forward + update]}, and whether they agree."""
    config = NetworkConfig(inputs=7, outputs=3, hidden=6, learning_rates=(0.0,) * 3,
                           momentum=0.0, init_scale=0.5)
    us, errors, rates = network_sequence(steps)
    replay, _ = _compiled_replays()
    result = {'compiled': [], 'python': []}
    for i in range(repeats + 1):  # the first, compiling, is not timed
        net = NeuralNetwork(config)
        data = type(net.data)(*(np.array(v, dtype=float) for v in net.data))
        start = time.perf_counter()
        replay(data, np.array(us), np.array(errors), rates)
        compiled = (time.perf_counter() - start) / steps * 1e6
        start = time.perf_counter()
        for u, e in zip(us, errors):
            net.forward(u)
            net.normalized_update(e, rates, 1e-3)
        python = (time.perf_counter() - start) / steps * 1e6
        if i:
            result['compiled'].append(compiled)
            result['python'].append(python)
    result['compiled_equals_python'] = (data.w1.tolist(), data.w2.tolist()) == (net.w1, net.w2)
    return result


def time_plant(steps=500, repeats=5):
    """Return {'compiled', 'python': [µs per control step]}, and whether they agree."""
    config = scenario('compensated').plant
    taus = [(20.0 * math.sin(0.01 * k), 5.0 * math.cos(0.013 * k)) for k in range(steps)]
    _, replay = _compiled_replays()
    result = {'compiled': [], 'python': []}
    for i in range(repeats + 1):  # the first, compiling, is not timed
        plant = Plant(config)
        h = config.period / config.substeps
        start = time.perf_counter()
        state = replay(plant.model, h, config.substeps, plant.state, np.array(taus))
        compiled = (time.perf_counter() - start) / steps * 1e6
        start = time.perf_counter()
        for tau in taus:
            plant.step(tau)
        python = (time.perf_counter() - start) / steps * 1e6
        if i:
            result['compiled'].append(compiled)
            result['python'].append(python)
    result['compiled_equals_python'] = state == plant.state
    return result


def run(duration=5.0, repeats=5, plant_steps=500, compile_time=True):
    """Run all core benchmarks; return a JSON-able dict of summaries."""
    core, same = time_core(duration, repeats)
    network = time_network(max(plant_steps, 10), repeats)
    plant = time_plant(plant_steps, repeats)
    result = {'duration': duration, 'repeats': repeats}
    for name in SCENARIOS:
        prefix = 'core' if name == 'compensated' else 'core_uncompensated'
        for clock, suffix in (('wall', 'us'), ('cpu', 'cpu_us')):
            fused, python = core[name, 'fused', clock], core[name, 'python', clock]
            result[f'{prefix}_{suffix}'] = summary(fused)
            result[f'{prefix}_python_{suffix}'] = summary(python)
            result[f'{prefix}_ratio{"" if clock == "wall" else "_cpu"}'] = (
                statistics.median(python) / statistics.median(fused))
        result[f'{prefix}_fused_equals_python'] = same[name]
    result.update({
        'nn_us': summary(network['compiled']), 'nn_python_us': summary(network['python']),
        'nn_compiled_equals_python': network['compiled_equals_python'],
        'plant_us': summary(plant['compiled']), 'plant_python_us': summary(plant['python']),
        'plant_compiled_equals_python': plant['compiled_equals_python'],
    })
    if compile_time:
        result['compile_s'], result['cached_s'] = time_compile()
    return result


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
    parser.add_argument('--no-compile', action='store_true',
                        help='skip timing the first compilation (two fresh processes)')
    parser.add_argument('--output', help='JSON file to write (default: stdout only)')
    ns = parser.parse_args(args)
    if not ns.duration > 0.0 or ns.repeats < 1 or ns.plant_steps < 1:
        parser.error('--duration must be > 0, --repeats and --plant-steps >= 1')
    result = run(ns.duration, ns.repeats, ns.plant_steps, not ns.no_compile)
    emit_json(result, ns.output)
    return 0


if __name__ == '__main__':
    sys.exit(main())
