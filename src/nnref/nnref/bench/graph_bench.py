"""In-process lockstep graph: µs per step and real-time factor per executor.

``python -m nnref.bench.graph_bench --duration 5 --repeats 3 --output graph.json`` runs
``nnref.nodes.graph.in_process.run_graph('compensated')`` (all nodes in one process, one
executor) with SingleThreadedExecutor and EventsExecutor, interleaved, each with and without the
probe that records what crosses the topics (``record=False``: plant, trajectory, compensator and
controller alone). The time is ``GraphRun.wall_time``: from the first spin to the plant's last
step. Interleaved with them: the messaging floor (``nnref.bench.messaging_floor``), the same
topics exchanged by nodes that compute nothing, on EventsExecutor.
"""

import argparse
import sys

from nnref.bench.core_bench import emit_json, summary
from nnref.bench.messaging_floor import run_floor
from nnref.nodes.graph.in_process import run_graph

PERIOD = 0.005
EXECUTORS = ('single', 'events')


def time_graph(duration=5.0, repeats=3, executors=EXECUTORS):
    """Return {key: [µs per step, ...]} for the compensated graph in lockstep.

    Keys: '<executor>' (graph alone), '<executor>_probe' (with the recording probe) and
    'floor' (the messaging floor, EventsExecutor).
    """
    out = {}
    for _ in range(repeats):
        for name in executors:
            for record in (False, True):
                run = run_graph('compensated', duration, executor=name, record=record,
                                timeout=60.0 + 20 * duration)
                key = name + ('_probe' if record else '')
                out.setdefault(key, []).append(run.wall_time / run.steps * 1e6)
        steps = int(round(duration / PERIOD))
        out.setdefault('floor', []).append(run_floor(steps, timeout=60.0 + 20 * duration)
                                           / steps * 1e6)
    return out


def main(args=None):
    """Command line: time the in-process graph, write/print JSON."""
    parser = argparse.ArgumentParser(prog='python -m nnref.bench.graph_bench',
                                     description='In-process lockstep graph benchmark.')
    parser.add_argument('--duration', type=float, default=5.0, help='sim time per run [s]')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--output', help='JSON file to write')
    ns = parser.parse_args(args)
    if not ns.duration > 0.0 or ns.repeats < 1:
        parser.error('--duration must be > 0 and --repeats >= 1')
    times = time_graph(ns.duration, ns.repeats)
    result = {'duration': ns.duration, 'repeats': ns.repeats}
    for name, samples in times.items():
        s = summary(samples)
        s['rtf'] = PERIOD * 1e6 / s['median']
        result[f'{name}_us'] = s
    emit_json(result, ns.output)
    return 0


if __name__ == '__main__':
    sys.exit(main())
