"""The table of scripts/bench.sh, from the JSON files of one run, and its BENCH line.

``python -m nnref.bench.report DIR`` reads DIR/core.json, graph.json, multiproc.json,
multiproc_recorded.json, floor.json, rt.json, twohost.json, recorder.json and memory.txt
(whichever exist; a
missing figure reads n/a in the table and nan or -1 in the BENCH line) and prints a markdown
table against the targets of issues 8, 14 and 22, then

``BENCH core_us=<float> core_python_us=<float> core_ratio=<float>
core_uncompensated_us=<float> nn_us=<float> inproc_us=<float> ratio=<float>
multiproc_rtf=<float> rt_missed=<int> rt_p99_ms=<float>`` as its last line (core_us: the
fused path on 'compensated'; core_python_us: the python path in the same run; core_ratio:
their ratio).
"""

import json
import math
import os
import platform
import re
import sys

PERIOD_US = 5000.0
BENCH_KEYS = ('core_us', 'core_python_us', 'core_ratio', 'core_uncompensated_us', 'nn_us',
              'inproc_us', 'ratio', 'multiproc_rtf', 'rt_missed', 'rt_p99_ms')
BENCH_LINE = re.compile(r'^BENCH core_us=\S+ core_python_us=\S+ core_ratio=\S+ '
                        r'core_uncompensated_us=\S+ nn_us=\S+ inproc_us=\S+ ratio=\S+ '
                        r'multiproc_rtf=\S+ rt_missed=-?\d+ rt_p99_ms=\S+$')


def load(directory, name):
    """Return the parsed JSON file DIR/name, or None."""
    path = os.path.join(directory, name)
    if not os.path.exists(path):
        return None
    with open(path, encoding='utf-8') as f:
        return json.load(f)


def load_memory(directory):
    """Return [(phase, process, kB)] from DIR/memory.txt."""
    path = os.path.join(directory, 'memory.txt')
    if not os.path.exists(path):
        return []
    rows = []
    for line in open(path, encoding='utf-8'):
        parts = line.split()
        if len(parts) == 3 and parts[2].isdigit():
            rows.append((parts[0], parts[1], int(parts[2])))
    return rows


def machine():
    """Return a one-line description of this machine."""
    model = ''
    try:
        for line in open('/proc/cpuinfo', encoding='utf-8'):
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    load = ''
    if hasattr(os, 'getloadavg'):
        load = ', load average %.2f %.2f %.2f' % os.getloadavg()
    return (f'{model or platform.processor()}, {os.cpu_count()} CPUs, Python '
            f'{platform.python_version()}, {platform.system()} {platform.release()}{load}')


def _median(data, key):
    if data is None or key not in data:
        return math.nan
    value = data[key]
    return float(value['median'] if isinstance(value, dict) else value)


def figures(directory):
    """Return (bench dict, table rows) of one bench run directory.

    The BENCH line's inproc_us and multiproc_rtf are the graph alone (no probe, no recorder:
    they are instruments, and their cost is in the rows next to them).
    """
    core, graph = load(directory, 'core.json'), load(directory, 'graph.json')
    multi, rt = load(directory, 'multiproc.json'), load(directory, 'rt.json')
    multi_rec, floor = load(directory, 'multiproc_recorded.json'), load(directory, 'floor.json')
    rec = load(directory, 'recorder.json')
    core_us, nn_us = _median(core, 'core_us'), _median(core, 'nn_us')
    alone = [us for us in (_median(graph, 'events_us'), _median(graph, 'single_us'))
             if not math.isnan(us)]
    inproc_us = min(alone) if alone else math.nan
    core_python_us = _median(core, 'core_python_us')
    bench = {
        'core_us': core_us, 'core_python_us': core_python_us,
        'core_ratio': core_python_us / core_us if core_us > 0 else math.nan,
        'core_uncompensated_us': _median(core, 'core_uncompensated_us'),
        'nn_us': nn_us, 'inproc_us': inproc_us,
        'ratio': inproc_us / core_us if core_us > 0 else math.nan,
        'multiproc_rtf': float(multi['rtf']) if multi else math.nan,
        'rt_missed': int(rt['missed_commands']) if rt else -1,
        'rt_p99_ms': _rt_p99(rt),
    }

    def f(x, fmt='%.1f'):
        return 'n/a' if x is None or (isinstance(x, float) and math.isnan(x)) else fmt % x

    def ok(good):
        return '' if good is None else ('met' if good else '**missed**')

    def spread(data, key):
        if data is None or key not in data:
            return ''
        s = data[key]
        return f' ({s["min"]:.1f}-{s["max"]:.1f}, n={s["n"]})'

    def same(data, key, what='the Python kernels'):
        if not data or key not in data:
            return ''
        return f' (bit for bit {what}: ' + ('yes' if data[key] else '**NO**') + ')'

    def target(value, limit, above=False):
        return ok(None if math.isnan(value) else (value >= limit if above else value <= limit))

    uncompensated = bench['core_uncompensated_us']
    ratio_uncompensated = _median(core, 'core_uncompensated_ratio')
    rows = [('core closed loop, µs/step (compensated; fused path: numba, nnref.core.fused)',
             f(core_us) + spread(core, 'core_us')
             + same(core, 'core_fused_equals_python', 'the python path'), '≤ 15',
             target(core_us, 15.0)),
            ('core closed loop, µs/step (compensated; python path: the objects, as the nodes)',
             f(core_python_us) + spread(core, 'core_python_us'), '', ''),
            ('core closed loop, python path / fused path (compensated, same run)',
             f(bench['core_ratio']), '≥ 3.5', target(bench['core_ratio'], 3.5, above=True)),
            ('core closed loop, CPU µs/step of the process, fused / python / ratio '
             '(compensated; uncompensated)',
             f'{f(_median(core, "core_cpu_us"))} / {f(_median(core, "core_python_cpu_us"))} / '
             f'{f(_median(core, "core_ratio_cpu"))}; '
             f'{f(_median(core, "core_uncompensated_cpu_us"))} / '
             f'{f(_median(core, "core_uncompensated_python_cpu_us"))} / '
             f'{f(_median(core, "core_uncompensated_ratio_cpu"))}', '', ''),
            ("core closed loop, µs/step (uncompensated 'uncertain'; fused path)",
             f(uncompensated) + spread(core, 'core_uncompensated_us')
             + same(core, 'core_uncompensated_fused_equals_python', 'the python path'),
             '≤ 10', target(uncompensated, 10.0)),
            ("core closed loop, µs/step (uncompensated 'uncertain'; python path; ratio)",
             f(_median(core, 'core_uncompensated_python_us'))
             + f'; {f(ratio_uncompensated)}x', '', ''),
            ('fused path, first run in a fresh process: empty numba cache (compiles) / cached, s',
             f(_median(core, 'compile_s')) + ' / ' + f(_median(core, 'cached_s'), '%.2f'), '',
             ''),
            ('network forward+update, µs: compiled kernels (the fused path)',
             f(nn_us, '%.2f') + spread(core, 'nn_us') + same(core, 'nn_compiled_equals_python'),
             '≤ 10', target(nn_us, 10.0)),
            ('network forward+update, µs: Python kernels (the compensator node)',
             f(_median(core, 'nn_python_us'), '%.2f'), '', ''),
            ('plant step (10 RK4 sub-steps), µs: compiled kernel',
             f(_median(core, 'plant_us'), '%.2f') + same(core, 'plant_compiled_equals_python'),
             '', ''),
            ('plant step, µs: Python kernel (the plant node)',
             f(_median(core, 'plant_python_us')), '', '')]
    for key, name in (('single', 'SingleThreadedExecutor'), ('events', 'EventsExecutor')):
        for suffix, what in (('', 'graph alone'), ('_probe', 'with the recording probe')):
            us = _median(graph, f'{key}{suffix}_us')
            rtf = PERIOD_US / us if us > 0 else math.nan
            rows.append((f'in-process lockstep graph, {name}, {what}: µs/step (x real time)',
                         f'{f(us, "%.0f")} ({f(rtf)}x)', '≤ 250 (≥ 20x)' if not suffix else '',
                         ok(None if math.isnan(us) else us <= 250.0) if not suffix else ''))
    floor_us = _median(graph, 'floor_us')
    floor_rtf = PERIOD_US / floor_us if floor_us > 0 else math.nan
    rows.append(('messaging floor: the same topics and QoS, nodes that compute nothing '
                 '(EventsExecutor): µs/step (x real time)',
                 f'{f(floor_us, "%.0f")} ({f(floor_rtf)}x)', '', ''))
    over_floor = inproc_us / floor_us if floor_us > 0 else math.nan
    rows.append(('ratio in-process graph (best executor, graph alone) / messaging floor '
                 "(issue 14's target ≤ 1.3 retired by issue 22: rclpy's floor)",
                 f(over_floor, '%.2f'), '', ''))
    rows.append(('ratio in-process graph / core (best executor, graph alone; the retired '
                 'target was ≤ 3, below the messaging floor)', f(bench['ratio']), '', ''))
    for data, what in ((multi, 'graph alone'),
                       (multi_rec, 'with the recorder (the target ≥ 3x retired by issue 22)')):
        label = f'multi-process lockstep graph, {what}: µs/step (x real time)'
        if data:
            rows.append((label, f'{data["us_per_step"]:.0f} ({data["rtf"]:.2f}x, '
                         f'{data["steps"]} steps)', '', ''))
        else:
            rows.append((label, 'n/a', '', ''))
    if floor:
        rows.append((f'machine floor: bare {floor["rate"]:.0f} Hz loop ({floor["policy"]}), '
                     'wake-up lateness p50 / p99 / max, ms',
                     f'{floor["late_p50_ms"]:.3f} / {floor["late_p99_ms"]:.3f} / '
                     f'{floor["late_max_ms"]:.1f}; {floor["late_over_1ms"]} of '
                     f'{floor["cycles"]} > 1 ms ({floor.get("stalls_over_1ms", "?")} stalls), '
                     f'{floor["late_over_period"]} > 1 period; steal {floor["steal_s"]:.2f} s',
                     '', ''))
    if rt:
        rows.append(('real-time 200 Hz: scheduling', rt.get('sched', 'SCHED_OTHER')
                     + (f'; CPU steal during the run {rt["steal_s"]:.2f} s'
                        if not math.isnan(rt.get('steal_s', math.nan)) else ''), '', ''))
        own = rt.get('plant_period_error_p99_ms') is not None
        if own:
            rows.append(("real-time: the plant's own tick period error p50 / p99 / max, ms "
                         '(its cycle)', f'{rt["plant_period_error_p50_ms"]:.3f} / '
                         f'{rt["plant_period_error_p99_ms"]:.3f} / '
                         f'{rt["plant_period_error_max_ms"]:.3f}', '≤ 1 (p99)',
                         ok(rt['plant_period_error_p99_ms'] <= 1.0)))
        rows.append(('real-time 200 Hz, period p50 / p99 / max, ms (probe receive times)',
                     f'{rt["period_p50_ms"]:.3f} / {rt["period_p99_ms"]:.3f} / '
                     f'{rt["period_max_ms"]:.3f} ({rt["messages"]} cycles)', '', ''))
        rows.append(('real-time: period error at the probe p99 / max, ms (plant tick + '
                     'transport + probe wake-up: an upper bound)',
                     f'{rt["error_p99_ms"]:.3f} / {rt["error_max_ms"]:.3f}',
                     '' if own else '≤ 1 (p99)', '' if own else ok(rt['error_p99_ms'] <= 1.0)))
        rows.append(('real-time: missed commands / late cycles (plant counters)',
                     f'{rt["missed_commands"]} / {rt["late_cycles"]}', '0 missed',
                     ok(rt['missed_commands'] == 0)))
        if 'missed_commands_on_time' in rt:
            rows.append(('real-time: missed commands while the plant kept time (this and the '
                         'previous tick within 1 ms)', f'{rt["missed_commands_on_time"]}', '',
                         ''))
        if 'bag_joint_commands' in rt:
            rows.append(('real-time: recorded /joint_states, /controller/joint_command',
                         f'{rt["bag_joint_states"]}, {rt["bag_joint_commands"]}', '', ''))
        rows += _timing_rows('real-time, one host', rt)
    else:
        rows.append(('real-time 200 Hz', 'n/a', '', ''))
    rows += _twohost_rows(load(directory, 'twohost.json'))
    if rec:
        detail = ', '.join(f'{b["achieved_rate"]:.0f}/s: {b["lost"]} lost'
                           for b in rec['bursts'])
        rows.append(('recorder, msgs/s sustained without loss',
                     f'{rec["sustained_msgs_per_s"]:.0f} ({detail})', '', ''))
    for phase, name, kb in load_memory(directory):
        rows.append((f'peak RSS (VmHWM), {name} [{phase}]', f'{kb / 1024:.1f} MiB', '', ''))
    return bench, rows


def _timing_rows(what, data):
    """Return the rows of the controller's reference latency and age (ReferenceTiming)."""
    rows = []
    for key, name in (('latency', 'reference latency at the controller (after the sensor data '
                                  'of its step)'),
                      ('age', 'reference age at its first use')):
        if f'reference_{key}_p99_ms' in data:
            rows.append((f'{what}: {name}, p50 / p99 / max, ms',
                         f'{data[f"reference_{key}_p50_ms"]:.2f} / '
                         f'{data[f"reference_{key}_p99_ms"]:.2f} / '
                         f'{data[f"reference_{key}_max_ms"]:.2f} '
                         f'({data[f"reference_{key}_samples"]:.0f} references)', '', ''))
    return rows


def _twohost_rows(two):
    """Return the rows of the two-host stage (nnref.bench.twohost), or why it did not run."""
    label = 'two hosts (cell on host A, compensator on host B; netns + veth, UDPv4)'
    if two is None:
        return [(label, 'n/a', '', '')]
    if 'skipped' in two:
        return [(label, f'not run: {two["skipped"]}', '', '')]
    ls, rt = two['lockstep'], two['realtime']
    rows = [(f'{label}, lockstep: x real time; max abs(tau - core)',
             f'{ls["rtf"]:.2f}x ({ls["steps"]} steps); {ls["max_tau_difference"]:.1e} N m',
             '', '')]
    for what, data in (('lockstep', ls), ('real time', rt)):
        rows.append((f'two hosts, {what}: bytes per step crossing the link A -> B / B -> A',
                     f'{data["a_to_b_bytes_per_step"]:.0f} / {data["b_to_a_bytes_per_step"]:.0f} '
                     f'({data["a_to_b_bytes"] + data["b_to_a_bytes"]} bytes in all)', '', ''))
        rows += _timing_rows(f'two hosts, {what}', data)
    rows.append(('two hosts, real time: missed commands / late cycles; scheduling; protective '
                 'stop; cycles in the bag', f'{rt["missed_commands"]} / {rt["late_cycles"]} of '
                 f'{rt["steps"]}; {rt["sched"]}; {"yes" if rt["protective_stop"] else "no"}; '
                 f'{rt["bag_joint_states"]}', '', ''))
    return rows


def _rt_p99(rt):
    """Return the BENCH rt_p99_ms: the plant's own tick period error, else the probe's."""
    if not rt:
        return math.nan
    own = rt.get('plant_period_error_p99_ms')
    return float(own if own is not None else rt['error_p99_ms'])


def bench_line(bench):
    """Return the machine-readable BENCH line."""
    return ('BENCH ' + ' '.join(
        f'{k}={int(bench[k])}' if k == 'rt_missed' else f'{k}={bench[k]:.3f}'
        for k in BENCH_KEYS))


def main(args=None):
    """Print the table and the BENCH line of a bench run directory."""
    argv = sys.argv[1:] if args is None else args
    if len(argv) != 1 or not os.path.isdir(argv[0]):
        print('usage: python -m nnref.bench.report DIR', file=sys.stderr)
        return 2
    bench, rows = figures(argv[0])
    print(f'machine: {machine()}')
    print()
    print('| figure | measured | target | |')
    print('|---|---|---|---|')
    for row in rows:
        print('| ' + ' | '.join(row) + ' |')
    print()
    print(bench_line(bench))
    return 0


if __name__ == '__main__':
    sys.exit(main())
