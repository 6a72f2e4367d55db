"""What the machine itself allows a 200 Hz loop: wake-up lateness of a bare loop, steal time.

No rclpy here. Sub-commands (``python -m nnref.bench.machine ...``):

- ``floor --duration S --rate HZ [--fifo PRIORITY] --output floor.json``: a loop that sleeps to
  absolute deadlines ``t0 + k / rate`` and does nothing else, with the scheduling policy of the
  real-time run (SCHED_FIFO when ``--fifo`` is given). Its lateness is what any node on this
  machine would see before doing any work: on a virtual machine, mostly the host taking the CPU.
- ``steal``: print the cumulative steal time of all CPUs [s] (``/proc/stat``), so that a run can
  report how long the hypervisor held the CPUs while it ran.
"""

import argparse
import json
import os
import sys
import time

import numpy as np


def steal_seconds(path='/proc/stat'):
    """Return the steal time of all CPUs since boot [s] (nan where /proc/stat has none)."""
    try:
        with open(path, encoding='ascii') as f:
            fields = f.readline().split()
    except OSError:
        return float('nan')
    if len(fields) < 9 or fields[0] != 'cpu':
        return float('nan')
    return int(fields[8]) / os.sysconf('SC_CLK_TCK')


def run_floor(duration, rate):
    """Return the lateness [s] of every wake-up of a bare loop at ``rate`` Hz."""
    period = 1.0 / rate
    n = int(round(duration * rate))
    late = np.empty(n)
    start = time.monotonic()
    for k in range(n):
        deadline = start + (k + 1) * period
        pause = deadline - time.monotonic()
        if pause > 0.0:
            time.sleep(pause)
        late[k] = time.monotonic() - deadline
    return late


def floor_stats(late, period):
    """Return lateness statistics [ms] and the cycles a 1 ms / one-period budget misses."""
    ms = late * 1e3
    over = ms > 1.0
    return {'cycles': int(ms.size), 'late_p50_ms': float(np.percentile(ms, 50)),
            'late_p99_ms': float(np.percentile(ms, 99)), 'late_max_ms': float(ms.max()),
            'late_over_1ms': int(np.sum(over)),
            'late_over_period': int(np.sum(ms > period * 1e3)),
            # A stall makes a run of late cycles (the loop catches up): count the runs.
            'stalls_over_1ms': int(np.sum(over[1:] & ~over[:-1]) + (1 if over[0] else 0))}


def main(args=None):
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog='python -m nnref.bench.machine',
                                     description='Timing floor of this machine.')
    sub = parser.add_subparsers(dest='command', required=True)
    floor = sub.add_parser('floor', help='lateness of a bare periodic loop')
    floor.add_argument('--duration', type=float, default=30.0, help='seconds to run')
    floor.add_argument('--rate', type=float, default=200.0, help='loop rate [Hz]')
    floor.add_argument('--fifo', type=int, default=0,
                       help='SCHED_FIFO priority (1-99); 0 = the default policy')
    floor.add_argument('--output', help='JSON file to write')
    sub.add_parser('steal', help='print the cumulative steal time of all CPUs [s]')
    ns = parser.parse_args(sys.argv[1:] if args is None else args)
    if ns.command == 'steal':
        print(f'{steal_seconds():.2f}')
        return 0
    if not (ns.duration > 0.0 and ns.rate > 0.0 and 0 <= ns.fifo <= 99):
        parser.error('--duration and --rate must be > 0, --fifo in 0-99')
    if ns.fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(ns.fifo))
        except OSError as exc:
            print(f'machine: error: cannot use SCHED_FIFO: {exc.strerror}', file=sys.stderr)
            return 1
    steal0 = steal_seconds()
    late = run_floor(ns.duration, ns.rate)
    result = floor_stats(late, 1.0 / ns.rate)
    result.update({'rate': ns.rate, 'policy': f'SCHED_FIFO {ns.fifo}' if ns.fifo else
                   'SCHED_OTHER', 'steal_s': steal_seconds() - steal0})
    text = json.dumps(result, indent=1)
    if ns.output:
        with open(ns.output, 'w', encoding='utf-8') as f:
            f.write(text + '\n')
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
