"""The bench's two-host stage: the sealed cell on host A, the compensator on host B.

``python -m nnref.bench.twohost --duration S --rt-duration S [--fifo NAME:PRIO ...]
--output twohost.json --logs DIR`` makes two hosts (network namespaces joined by a veth pair,
``nnref.bench.hosts``: own loopback, own /dev/shm, Fast DDS on UDPv4, multicast discovery on
the link) and runs ``scripts/cell.sh --record`` on host A and ``scripts/compensator.sh`` on
host B twice: in lockstep for S sim seconds and in real time for S wall seconds (``--fifo``:
the nodes under SCHED_FIFO at these priorities once the real-time plant has its subscribers,
before step 0, as the bench does on one host). It writes per run the bytes that crossed the
link (each way, per step), the controller's reference timing (``ReferenceTiming``: latency of
the reference after the sensor data of its step, age at first use; p50 / p99 / max on its own
clock, as it logs them at shutdown), the plant's counters, and for lockstep the speed and the
largest torque difference to the core.
Where two hosts cannot be made (not root, no ``ip``), it writes ``{"skipped": reason}`` and
exits 0: ``nnref.bench.report`` says why.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time

from nnref.bench.hosts import TwoHosts, unavailable
from nnref.bench.process_bench import last_counters, plant_span, reference_timing_logged
from nnref.lockstep.plant import HANDSHAKE_MARK, READY_MARK

# The repository (scripts/env.sh exports it; the workspace build links back to src/).
ROOT = os.environ.get('NNREF_ROOT') or os.path.abspath(
    os.path.join(os.path.dirname(os.path.realpath(__file__)), '..', '..', '..', '..'))


def cell_command(bag, logs, duration, realtime):
    """Return the command line of scripts/cell.sh for a recorded run."""
    return ['bash', os.path.join(ROOT, 'scripts', 'cell.sh'), '--scenario', 'uncertain',
            '--duration', str(duration), '--record', bag, '--logs', logs,
            *(['--realtime'] if realtime else [])]


def compensator_command(realtime):
    """Return the command line of scripts/compensator.sh."""
    return ['bash', os.path.join(ROOT, 'scripts', 'compensator.sh'),
            *(['--realtime'] if realtime else [])]


def _start(host, args, env, log):
    with open(log, 'w') as out:
        return subprocess.Popen(host.command(args), env=env, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc, timeout=20.0):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        return None


def _has_text(path, text):
    if not os.path.exists(path):
        return False
    with open(path, encoding='utf-8', errors='replace') as f:
        return text in f.read()


def _wait_text(path, text, timeout, procs):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if _has_text(path, text):
            return True
        if any(p.poll() is not None for p in procs):
            return False
        time.sleep(0.05)
    return False


def _set_fifo(hosts, priorities):
    """Move the node processes of both hosts to SCHED_FIFO; return a label of what was done."""
    moved = []
    for host in (hosts.a, hosts.b):
        for pid, name in host.nodes().items():
            if name in priorities:
                done = subprocess.run(['chrt', '-a', '-f', '-p', str(priorities[name]),
                                       str(pid)], capture_output=True, text=True)
                if done.returncode != 0:
                    return f'SCHED_OTHER (chrt refused: {done.stderr.strip()})'
                moved.append(f'{name}:{priorities[name]}')
    return f'SCHED_FIFO ({" ".join(sorted(moved))})'


def run(hosts, directory, duration, realtime, domain_id, fifo=None):
    """Run the cell on host A and the compensator on host B once; return the figures."""
    mode = 'realtime' if realtime else 'lockstep'
    logs = os.path.join(directory, mode)
    os.makedirs(logs, exist_ok=True)
    bag = os.path.join(directory, f'twohost-{mode}.mcap')
    if os.path.exists(bag):
        os.remove(bag)
    env_a = hosts.a.environment(domain_id, 'subnet')
    env_b = hosts.b.environment(domain_id, 'subnet')
    before = (hosts.a.counters(), hosts.b.counters())
    comp = _start(hosts.b, compensator_command(realtime), env_b,
                  os.path.join(logs, 'compensator.out'))
    cell = _start(hosts.a, cell_command(bag, logs, duration, realtime), env_a,
                  os.path.join(logs, 'cell.out'))
    sched = 'SCHED_OTHER'
    try:
        if realtime and fifo:
            plant_log = os.path.join(logs, 'plant.log')
            if not _wait_text(plant_log, READY_MARK, 150, (cell, comp)):
                raise RuntimeError(f'{mode}: the real-time plant never had its subscribers '
                                   f'(logs in {logs})')
            sched = _set_fifo(hosts, fifo)  # before step 0, as scripts/lib/graph.sh does
            if _has_text(plant_log, HANDSHAKE_MARK):
                sched += ' (set after the handshake)'

        rc = cell.wait(timeout=240 + 20 * duration)
    except subprocess.TimeoutExpired:
        rc = None
    finally:
        _stop(cell)
        comp_rc = _stop(comp)
    after = (hosts.a.counters(), hosts.b.counters())
    if rc != 0 or comp_rc != 0:
        raise RuntimeError(f'{mode}: cell exit {rc}, compensator exit {comp_rc} '
                           f'(logs in {logs})')
    from nnref.analysis.reader import read_bag  # mcap decoding is slow to import
    data = read_bag(bag)
    controller, plant = last_counters(data, 'controller'), last_counters(data, 'plant')
    steps = int(round(duration / 0.005))
    recorded = len({(m.header.stamp.sec, m.header.stamp.nanosec)
                    for _, m in data.messages.get('/joint_states', [])})
    a_to_b = after[1]['rx_bytes'] - before[1]['rx_bytes']
    b_to_a = after[0]['rx_bytes'] - before[0]['rx_bytes']
    out = {'steps': steps, 'a_to_b_bytes': a_to_b, 'b_to_a_bytes': b_to_a,
           'a_to_b_bytes_per_step': a_to_b / max(steps, 1),
           'b_to_a_bytes_per_step': b_to_a / max(steps, 1),
           'bag_truncated': data.truncated, 'bag_joint_states': recorded,
           'bag_joint_commands': len(data.messages.get('/controller/joint_command', [])),
           'protective_stop': int(controller.get('protective_stop', 0)),
           'references_held': int(controller.get('references_held', 0))}
    # The controller's figures of the whole run, logged at its shutdown (its last /diagnostics
    # in the bag may be a second older).
    with open(os.path.join(logs, 'controller.log'), encoding='utf-8', errors='replace') as f:
        out.update(reference_timing_logged(f))
    if realtime:
        out['sched'] = sched
        for key in ('missed_commands', 'late_cycles'):
            out[key] = int(plant.get(key, 0))
        if 'period_error_p99_ms' in plant:
            out['plant_period_error_p99_ms'] = float(plant['period_error_p99_ms'])
    else:
        with open(os.path.join(logs, 'plant.log'), encoding='utf-8', errors='replace') as f:
            n, seconds = plant_span(f)
        out.update(us_per_step=seconds / n * 1e6, rtf=n * 0.005 / seconds)
        out['max_tau_difference'] = _core_difference(data, duration)
    return out


def _core_difference(data, duration):
    """Return max |tau - core tau| of a lockstep bag (the compensated core run) [N m]."""
    import numpy as np

    from nnref.core.scenarios import scenario
    from nnref.core.simulation import simulate
    from nnref.nodes.interface.messages import StepClock

    steps = StepClock(0.005)
    tau = {steps.index(m.header.stamp): list(m.effort)
           for _, m in data.messages['/controller/joint_command']}
    core = simulate(scenario('compensated'), duration)
    if sorted(tau) != list(range(len(core.tau))):
        return float('nan')
    return float(np.max(np.abs(np.array([tau[k] for k in sorted(tau)]) - core.tau)))


def main(args=None):
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog='python -m nnref.bench.twohost')
    parser.add_argument('--duration', type=float, required=True, help='lockstep sim seconds')
    parser.add_argument('--rt-duration', type=float, required=True, help='real-time seconds')
    parser.add_argument('--fifo', nargs='*', default=[], metavar='NAME:PRIO',
                        help='SCHED_FIFO priorities of the real-time nodes')
    parser.add_argument('--domain', type=int, default=0, help='ROS_DOMAIN_ID of the hosts')
    parser.add_argument('--logs', required=True)
    parser.add_argument('--output', required=True)
    ns = parser.parse_args(args)
    fifo = {entry.split(':')[0]: int(entry.split(':')[1]) for entry in ns.fifo}
    reason = unavailable()
    if reason is not None:
        result = {'skipped': reason}
    else:
        os.makedirs(ns.logs, exist_ok=True)
        try:
            with TwoHosts() as hosts:
                result = {'link': 'veth pair between two network namespaces; Fast DDS UDPv4, '
                                  'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET',
                          'lockstep': run(hosts, ns.logs, ns.duration, False, ns.domain),
                          'realtime': run(hosts, ns.logs, ns.rt_duration, True, ns.domain,
                                          fifo)}
        except (RuntimeError, OSError) as error:
            print(f'twohost: error: {error}', file=sys.stderr)
            return 1
    with open(ns.output, 'w', encoding='utf-8') as f:
        json.dump(result, f, indent=1)
        f.write('\n')
    print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
