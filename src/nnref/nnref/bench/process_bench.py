"""Evaluation of the multi-process runs of scripts/bench.sh (logs, probe files, bags).

Sub-commands (each writes one JSON file for ``nnref.bench.report``):

- ``span PLANT_LOG --output multiproc.json``: steps and wall time between the plant's
  'starting:' and 'finished N steps' log lines (rcutils stamps them with the system clock);
- ``realtime --probe FILE --bag BAG [--controller-log LOG] --output rt.json``:
  receive-interval statistics of the timing probe, the plant's own counters (late_cycles,
  missed_commands) from its last /diagnostics in the bag, and the controller's reference
  timing as it logged it at shutdown (else from its last /diagnostics);
- ``recorder --sent sent.json --bag BAG --output recorder.json``: messages sent and recorded
  per burst of ``nnref.bench.burst``.
"""

import argparse
import json
import re
import sys

import numpy as np

LOG_LINE = re.compile(r'\[(?:INFO|WARN|ERROR|DEBUG)\] \[(\d+\.\d+)\] \[plant\]: (.*)')
FINISHED = re.compile(r'finished (\d+) steps')


def plant_span(lines):
    """Return (steps, seconds) from the plant's 'starting:' to its 'finished N steps' line."""
    start = end = steps = None
    for line in lines:
        m = LOG_LINE.search(line)
        if not m:
            continue
        stamp, text = float(m.group(1)), m.group(2)
        if text.startswith('starting:') and start is None:
            start = stamp
        f = FINISHED.search(text)
        if f:
            end, steps = stamp, int(f.group(1))
    if start is None or end is None:
        raise ValueError('no plant starting/finished lines in the log')
    return steps, end - start


def period_stats(receive_ns, period):
    """Return receive-interval statistics [ms] of a sorted series of receive times [ns]."""
    t = np.asarray(receive_ns, dtype=np.int64)
    if t.size < 3:
        raise ValueError(f'too few messages for period statistics: {t.size}')
    dt = np.diff(t) * 1e-6
    err = np.abs(dt - period * 1e3)
    return {'messages': int(t.size), 'period_p50_ms': float(np.percentile(dt, 50)),
            'period_p99_ms': float(np.percentile(dt, 99)), 'period_max_ms': float(dt.max()),
            'period_min_ms': float(dt.min()), 'error_p99_ms': float(np.percentile(err, 99)),
            'error_max_ms': float(err.max()), 'late_over_1ms': int(np.sum(err > 1.0)),
            'gaps_over_1_5_periods': int(np.sum(dt > 1.5 * period * 1e3))}


def read_probe(path):
    """Return the receive times [ns] and stamps [ns] of a timing-probe file."""
    rows = [tuple(int(x) for x in line.split()) for line in open(path, encoding='utf-8')
            if line.strip()]
    return [r[0] for r in rows], [r[1] for r in rows]


def last_counters(bag, node='plant'):
    """Return the counters of the last /diagnostics status named ``node`` in a Bag."""
    values = {}
    for _, msg in bag.messages.get('/diagnostics', []):
        for status in msg.status:
            if status.name == node:
                values = {kv.key: kv.value for kv in status.values}
    return {k: int(v) if v.lstrip('-').isdigit() else v for k, v in values.items()}


TIMING_KEYS = tuple(f'reference_{what}_{q}' for what in ('latency', 'age')
                    for q in ('p50_ms', 'p99_ms', 'max_ms', 'samples'))


def reference_timing(counters):
    """Return the controller's reference latency and age figures (floats) of its counters."""
    return {key: float(counters[key]) for key in TIMING_KEYS if key in counters}


def reference_timing_logged(lines):
    """Return the reference timing the controller logs at shutdown (the last such line)."""
    found = {}
    for line in lines:
        if '[controller]: reference timing: ' in line:
            pairs = line.split('reference timing: ', 1)[1].split()
            found = reference_timing(dict(p.split('=', 1) for p in pairs if '=' in p))
    return found


def burst_counts(bag, topic):
    """Return {burst number: messages recorded} from the stamps of ``topic`` in a Bag."""
    counts = {}
    for _, msg in bag.messages.get(topic, []):
        counts[msg.header.stamp.sec] = counts.get(msg.header.stamp.sec, 0) + 1
    return counts


def _write(path, data):
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=1)
        f.write('\n')
    print(json.dumps(data))


def main(args=None):
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog='python -m nnref.bench.process_bench')
    sub = parser.add_subparsers(dest='command', required=True)
    span = sub.add_parser('span')
    span.add_argument('log')
    span.add_argument('--period', type=float, default=0.005)
    span.add_argument('--output', required=True)
    rt = sub.add_parser('realtime')
    rt.add_argument('--probe', required=True)
    rt.add_argument('--bag', required=True)
    rt.add_argument('--period', type=float, default=0.005)
    rt.add_argument('--sched', default='SCHED_OTHER', help='scheduling of the graph, a label')
    rt.add_argument('--steal', type=float, default=float('nan'),
                    help='CPU steal time during the run [s]')
    rt.add_argument('--controller-log', help="the controller's log (its final timing)")
    rt.add_argument('--output', required=True)
    rec = sub.add_parser('recorder')
    rec.add_argument('--sent', required=True)
    rec.add_argument('--bag', required=True)
    rec.add_argument('--output', required=True)
    ns = parser.parse_args(args)
    if ns.command == 'span':
        with open(ns.log, encoding='utf-8', errors='replace') as f:
            steps, seconds = plant_span(f)
        us = seconds / steps * 1e6
        _write(ns.output, {'steps': steps, 'seconds': seconds, 'us_per_step': us,
                           'rtf': ns.period * 1e6 / us})
        return 0
    from nnref.analysis.reader import read_bag  # only here: mcap decoding is slow to import
    if ns.command == 'realtime':
        receive, stamps = read_probe(ns.probe)
        # Step 0 is the start handshake (published, then held until its command arrives): the
        # 200 Hz cycle starts with step 1.
        handshake = min(stamps)
        receive = [r for r, s in zip(receive, stamps) if s != handshake]
        data = period_stats(receive, ns.period)
        data['stamps_unique'] = len(set(stamps))
        data['sched'], data['steal_s'] = ns.sched, ns.steal
        bag = read_bag(ns.bag, topics=['/diagnostics', '/joint_states',
                                       '/controller/joint_command'])
        counters = last_counters(bag)
        data['plant_counters'] = counters
        data['late_cycles'] = int(counters.get('late_cycles', 0))
        data['missed_commands'] = int(counters.get('missed_commands', 0))
        data['missed_commands_on_time'] = int(counters.get('missed_commands_on_time', 0))
        for q in ('p50', 'p99', 'max'):  # the plant's own tick timing (its last /diagnostics)
            value = counters.get(f'period_error_{q}_ms')
            data[f'plant_period_error_{q}_ms'] = float(value) if value is not None else None
        data.update(reference_timing(last_counters(bag, 'controller')))
        if ns.controller_log:
            with open(ns.controller_log, encoding='utf-8', errors='replace') as f:
                data.update(reference_timing_logged(f))
        data['bag_joint_states'] = len(bag.messages.get('/joint_states', []))
        data['bag_joint_commands'] = len(bag.messages.get('/controller/joint_command', []))
        _write(ns.output, data)
        return 0
    with open(ns.sent, encoding='utf-8') as f:
        sent = json.load(f)
    counts = burst_counts(read_bag(ns.bag, topics=[sent['topic']]), sent['topic'])
    rows = []
    for i, burst in enumerate(sent['bursts']):
        got = counts.get(i + 1, 0)
        rows.append(dict(burst, recorded=got, lost=burst['sent'] - got))
    lossless = [r['achieved_rate'] for r in rows if r['lost'] == 0]
    _write(ns.output, {'bursts': rows,
                       'sustained_msgs_per_s': max(lossless) if lossless else 0.0})
    return 0


if __name__ == '__main__':
    sys.exit(main())
